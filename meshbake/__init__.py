"""meshbake: bake maps (normal, height, AO, bent normal, thickness, the high's material, ...) from a high-poly
mesh onto a low-poly mesh, and apply height maps as displacement.

The public API, loaded on first use so that ``import meshbake`` (and the CLI's ``--help``) stays fast:
    bake(high, low, ...) -> BakeResult     (high: a path, a mesh, or prepare_high(path))
    tangents(mesh, method="mikktspace") -> (V, 4) array
    unwrap(mesh, ...) -> trimesh.Trimesh
    load_mesh(path) -> trimesh.Trimesh
    height_to_normal(height, ...) -> (H, W, 3) array; normal_to_height(normals, ...) -> (H, W)
    displace(mesh, height, ...) -> trimesh.Trimesh
    decimate(mesh, faces=None, ratio=None, decimator="fast", ...) -> trimesh.Trimesh
    MAPS: the map registry (meshbake.maps)
    batch.plan(assets, out, ...) / batch.run(jobs, ...)
    preview.render(mesh, ...) -> (H, W, 3) uint8     (needs the `preview` extra)
    report(out_dir) -> Path     OUT/index.html: a static page of the bake(s) or batch in OUT, with a 3D view

The packages, from the bottom up (a package imports only those below it):
    core     errors, argument checks, paths, atomic writes, memory, threads, signals
    mesh     geometry on arrays: normals, tangents (MikkTSpace), UV unwrap, UDIM tiles, topology
    io       readers and writers: OBJ, MTL, PLY, STL, glTF/GLB, PNG, EXR
    remesh   subdivision and decimation (pymeshlab, GPL, only behind remesh.meshlab)
    height   height maps to normals and back, displacement
    preview  the OpenGL preview (and the QA's rendered error)
    maps     one module per baked map and the registry MAPS
    baking   the pipeline: settings, rasterise, rays, bands, finish, pad, groups, output
    batch    many assets, locally or on Dask
    report   static HTML reports of bakes and batches (three.js vendored), opened from the file system
"""

from importlib import import_module

from meshbake.core.errors import InputError, MeshbakeError, UsageError
from meshbake.core.version import __version__

_API = {  # public name -> the module that defines it
    "bake": "meshbake.baking.pipeline", "BakeResult": "meshbake.baking.result",
    "prepare_high": "meshbake.baking.raycast", "HighScene": "meshbake.baking.raycast",
    "tangents": "meshbake.mesh.tangent_space", "unwrap": "meshbake.mesh.uv_unwrap",
    "load_mesh": "meshbake.io.load", "height_to_normal": "meshbake.height.heightmap",
    "normal_to_height": "meshbake.height.heightmap", "displace": "meshbake.height.displacement",
    "decimate": "meshbake.remesh.decimate", "MAPS": "meshbake.maps", "report": "meshbake.report",
}
_PACKAGES = ("batch", "preview", "maps", "baking", "core", "io", "mesh", "remesh", "height")


def __getattr__(name):
    if name in _API:
        value = getattr(import_module(_API[name]), name)
    elif name in _PACKAGES:
        value = import_module(f"{__name__}.{name}")
    else:
        raise AttributeError(f"module 'meshbake' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_API) | set(_PACKAGES))


__all__ = [*_API, "InputError", "MeshbakeError", "UsageError", "__version__"]
