"""meshbake: bake normal, height, AO, bent-normal and thickness maps from a high-poly mesh onto a low-poly mesh.

The public API (see README.md, "Library"):
    bake(high, low, ...) -> BakeResult     (high: a path, a mesh, or prepare_high(path))
    tangents(mesh, method="mikktspace") -> (V, 4) array   (meshbake.mikktspace: per-corner arrays)
    unwrap(mesh, ...) -> trimesh.Trimesh
    load_mesh(path) -> trimesh.Trimesh
    height_to_normal(height, ...) -> (H, W, 3) array; normal_to_height(normals, ...) -> (H, W)
    displace(mesh, height, ...) -> trimesh.Trimesh
    decimate(mesh, faces=None, ratio=None, decimator="fast", ...) -> trimesh.Trimesh
    batch.plan(assets, out, ...) / batch.run(jobs, ...)   (loaded on first use)
    preview.render(mesh, ...) -> (H, W, 3) uint8           (loaded on first use)
"""

from .decimate import decimate  # the function; the module is importlib.import_module("meshbake.decimate")
from .displacement import displace
from .errors import InputError, MeshbakeError, UsageError
from .heightmap import height_to_normal, normal_to_height
from .load import load_mesh
from .pipeline import BakeResult, bake
from .raycast import HighScene, prepare_high
from .tangent_space import tangents
from .uv_unwrap import unwrap

__version__ = "0.1.0"


def __getattr__(name):
    # ``meshbake.batch`` and ``meshbake.preview`` load on first use (preview needs OpenGL).
    if name in ("batch", "preview"):
        import importlib

        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'meshbake' has no attribute {name!r}")

__all__ = ["bake", "BakeResult", "prepare_high", "HighScene", "tangents", "unwrap", "load_mesh", "height_to_normal", "normal_to_height",
           "displace", "decimate",
           "InputError", "MeshbakeError", "UsageError", "__version__"]
