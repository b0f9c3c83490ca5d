"""Write a mesh as OBJ, PLY (binary) or GLB, atomically.

GLB goes through ``meshbake.io.gltf`` (with meshbake's tangents, so it validates and
normal maps work on it); a mesh without UVs (no tangents) and OBJ and PLY go
through trimesh's exporters.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from meshbake.core.atomic import write_bytes
from meshbake.core.errors import MeshbakeError, UsageError

FORMATS = (".obj", ".ply", ".glb")


def write_mesh(path, mesh) -> Path:
    path = Path(path)
    ext = path.suffix.lower()
    if not np.isfinite(np.asarray(mesh.vertices)).all():  # never write inf or NaN
        raise MeshbakeError(f"{path}: the mesh has non-finite vertex positions (is the scale too large?)")
    if ext == ".glb" and getattr(mesh.visual, "uv", None) is None:  # e.g. a decimated mesh: no tangents
        data = mesh.export(file_type="glb", include_normals=True)
    elif ext == ".glb":
        from meshbake.mesh.tangent_space import split_tangent_space

        from .gltf import encode_glb

        mesh, _, frames = split_tangent_space(mesh)  # MikkTSpace, split where a vertex needs two frames
        data = encode_glb(mesh.vertices, mesh.vertex_normals, mesh.visual.uv, frames, mesh.faces)
    elif ext == ".ply":
        data = mesh.export(file_type="ply", encoding="binary")
    elif ext == ".obj":
        data = mesh.export(file_type="obj", include_normals=True, include_texture=True, write_texture=False)
        data = data.decode() if isinstance(data, bytes) else data
        # No .mtl file is written: drop trimesh's reference to one, which would dangle.
        data = "".join(line for line in data.splitlines(keepends=True)
                       if not line.startswith(("mtllib ", "usemtl "))).encode()
    else:
        raise UsageError(f"{path}: unsupported output format {ext!r} (use {', '.join(FORMATS)})")
    return write_bytes(path, data)
