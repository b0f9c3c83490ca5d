"""Write a mesh as OBJ, PLY (binary) or GLB, atomically.

GLB goes through ``meshbake.gltf`` (with meshbake's tangents, so it validates and
normal maps work on it); OBJ and PLY through trimesh's exporters.
"""

from __future__ import annotations

from pathlib import Path

from .atomic import write_bytes
import numpy as np

from .errors import MeshbakeError, UsageError


FORMATS = (".obj", ".ply", ".glb")


def write_mesh(path, mesh) -> Path:
    path = Path(path)
    ext = path.suffix.lower()
    if not np.isfinite(np.asarray(mesh.vertices)).all():  # never write inf or NaN
        raise MeshbakeError(f"{path}: the mesh has non-finite vertex positions (is the scale too large?)")
    if ext == ".glb":
        from .gltf import encode_glb
        from .tangent_space import split_tangent_space

        mesh, _, frames = split_tangent_space(mesh)  # MikkTSpace, split where a vertex needs two frames
        data = encode_glb(mesh.vertices, mesh.vertex_normals, mesh.visual.uv, frames, mesh.faces)
    elif ext == ".ply":
        data = mesh.export(file_type="ply", encoding="binary")
    elif ext == ".obj":
        data = mesh.export(file_type="obj", include_normals=True, include_texture=True, write_texture=False)
        data = data.encode() if isinstance(data, str) else data
    else:
        raise UsageError(f"{path}: unsupported output format {ext!r} (use {', '.join(FORMATS)})")
    return write_bytes(path, data)
