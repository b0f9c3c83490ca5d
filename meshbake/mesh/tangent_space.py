"""Per-vertex tangent frames of a mesh: MikkTSpace (default) or Lengyel.

Contract
- In: a mesh with per-vertex positions, normals and UVs (OBJ convention: v runs
  up, so v = 1 is the top row of the image).
- ``METHODS``: "mikktspace" (``meshbake.mesh.mikktspace``, the tangents Blender,
  Unity and Unreal recompute), "lengyel" (below, meshbake's original one) or
  "file": the mesh's own (V, 4) ``metadata["tangents"]`` (a glTF's TANGENT, see
  :mod:`meshbake.io.load`), xyz made unit, used as they are: no split, the
  mesh itself, ``vertex_map`` the identity. A mesh without them on every
  vertex (or whose vertices changed since, e.g. unwrapped) is an
  ``InputError`` naming it.
- ``split_tangent_space(mesh, method) -> (new_mesh, vertex_map, frames)``: the
  mesh with vertices duplicated where one vertex needs two frames, and its
  (V', 4) frames; ``new.vertices == mesh.vertices[vertex_map]``, positions,
  normals and UVs copied exactly. MikkTSpace gives frames per corner: a
  vertex is split wherever two of its corners got different tangents or
  signs. Lengyel: ``split_handedness`` then ``tangents``. The bake uses this.
- ``tangents(mesh, method="mikktspace") -> (V, 4)``: per vertex, no split; a
  vertex whose MikkTSpace corners differ takes its first corner's frame (use
  ``split_tangent_space`` for exact frames). A MikkTSpace tangent of zero
  length (no usable triangle around a vertex) becomes the fallback below.

Lengyel ("Computing Tangent Space Basis Vectors for an Arbitrary Mesh", 2001)
- ``tangents(mesh, "lengyel") -> (V, 4) float64``: xyz is the unit tangent, the
  direction of increasing u, made orthogonal to the vertex normal by
  Gram-Schmidt; w = +1 or -1 is the handedness, chosen so that
  ``B = w * cross(N, T)`` points along increasing v (toward the top of the
  image). That is the glTF 2.0 / MikkTSpace convention: a viewer rebuilds
  the bitangent exactly that way, and glTF's downward t does not change w.
- Mirrored UVs (negative UV-area triangles) get w = -1. A vertex shared by
  triangles of both handednesses cannot carry one frame for both; use
  ``split_handedness`` first (the bake does) so each vertex has one.
  Without the split, a vertex takes the handedness of the larger UV area.
- Degenerate UV triangles (zero UV area) contribute nothing; a vertex left
  with no usable tangent gets a fallback unit vector orthogonal to its
  normal, w = +1. No NaN comes out.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from meshbake.core.errors import UsageError

from .interp import scatter_sum
from .modes import TANGENT_METHODS as METHODS

if TYPE_CHECKING:  # annotations only: imported where used, not at start-up
    import trimesh
_DET_EPS = 1e-20


def _uv_of(mesh: trimesh.Trimesh) -> np.ndarray:
    uv = getattr(mesh.visual, "uv", None)
    if uv is None or len(uv) != len(mesh.vertices):
        raise UsageError("tangents need per-vertex UVs")
    return np.asarray(uv, dtype=np.float64)


def face_derivatives(positions, uv, faces):
    """Per face dP/du, dP/dv and the signed UV-area determinant."""
    p = positions[faces]
    t = uv[faces]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    d1, d2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    ok = np.abs(det) > _DET_EPS * np.maximum(1.0, np.abs(d1).max() * np.abs(d2).max())
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)[:, None]
    dpdu = (d2[:, 1:2] * e1 - d1[:, 1:2] * e2) * inv
    dpdv = (d1[:, 0:1] * e2 - d2[:, 0:1] * e1) * inv
    return dpdu, dpdv, np.where(ok, det, 0.0)


def vertex_handedness(faces, det, n_vertices):
    """+1/-1 per vertex: the sign of the larger summed UV area around it."""
    signed = np.bincount(faces.reshape(-1), weights=np.repeat(det, 3), minlength=n_vertices)
    return np.where(signed < 0, -1.0, 1.0)


def fallback_tangent(normals: np.ndarray) -> np.ndarray:
    """A unit vector orthogonal to each normal (for frames with no UV information)."""
    axis = np.zeros_like(normals)
    axis[np.arange(len(normals)), np.argmin(np.abs(normals), axis=1)] = 1.0
    t = axis - normals * np.sum(axis * normals, axis=1, keepdims=True)
    return t / np.linalg.norm(t, axis=1, keepdims=True)


def tangent_frames(positions, normals, uv, faces) -> np.ndarray:
    """The array form of :func:`tangents` (see the module contract)."""
    positions = np.asarray(positions, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    n = len(positions)
    dpdu, dpdv, det = face_derivatives(positions, np.asarray(uv, dtype=np.float64), faces)
    w = vertex_handedness(faces, det, n)
    # A face only feeds vertices of its own handedness: opposite frames would cancel.
    face_sign = np.where(det < 0, -1.0, 1.0)
    agree = (w[faces] == face_sign[:, None]) & (det != 0)[:, None]
    idx = faces[agree]
    keep = agree.reshape(-1)
    t_acc, b_acc = (scatter_sum(idx, np.repeat(d, 3, axis=0)[keep], n) for d in (dpdu, dpdv))
    # Gram-Schmidt: t' = normalize(t - n (n.t)).
    t = t_acc - normals * np.sum(normals * t_acc, axis=1, keepdims=True)
    length = np.linalg.norm(t, axis=1)
    scale = np.maximum(np.linalg.norm(t_acc, axis=1), 1e-300)
    bad = ~(length > 1e-9 * scale) | ~np.isfinite(length) | (length == 0)
    t = t / np.where(bad, 1.0, length)[:, None]
    if bad.any():
        t[bad] = fallback_tangent(normals[bad])
    # Handedness from the accumulated bitangent where there is one, else the UV area sign.
    hand = np.sum(np.cross(normals, t) * b_acc, axis=1)
    w = np.where(hand < 0, -1.0, np.where(hand > 0, 1.0, w))
    w[bad] = np.where(np.linalg.norm(b_acc[bad], axis=1) > 0, w[bad], 1.0)
    return np.column_stack([t, w])


def check_method(method: str) -> str:
    if method not in METHODS:
        raise UsageError(f"tangents must be {', '.join(METHODS[:-1])} or {METHODS[-1]}, got {method!r}")
    return method


def tangents(mesh: trimesh.Trimesh, method: str = "mikktspace") -> np.ndarray:
    """Per-vertex TANGENT (V, 4) of a mesh with UVs and vertex normals (see the contract)."""
    import trimesh  # here, not at the top: the batch planner reads METHODS without trimesh

    if not isinstance(mesh, trimesh.Trimesh):
        raise UsageError(f"tangents need a trimesh.Trimesh, got {type(mesh).__name__}")
    _uv_of(mesh)
    if check_method(method) == "file":
        return file_frames(mesh)
    if method == "lengyel":
        return tangent_frames(mesh.vertices, mesh.vertex_normals, _uv_of(mesh), mesh.faces)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    corner = mikktspace_corners(mesh)
    first = _first_corner(faces.reshape(-1), len(mesh.vertices))
    return _vertex_frames(corner, first, np.asarray(mesh.vertex_normals, dtype=np.float64))


def _first_corner(vertex, n_vertices):
    """Per vertex the index of its first corner in ``vertex`` (the faces, flat); -1 if unused."""
    used, first_index = np.unique(vertex, return_index=True)
    first = np.full(n_vertices, -1)
    first[used] = first_index
    return first


def mikktspace_corners(mesh: trimesh.Trimesh) -> np.ndarray:
    """(3F, 4) MikkTSpace frames of the mesh's face corners."""
    from .mikktspace import corner_tangents

    corners = np.asarray(mesh.faces, dtype=np.int64).reshape(-1)
    # MikkTSpace reads float32 anyway: gather float32 (half the memory traffic, the same result).
    return corner_tangents(*(np.asarray(a, dtype=np.float32)[corners]
                             for a in (mesh.vertices, mesh.vertex_normals, _uv_of(mesh))))


def _vertex_frames(corner_frames, source, normals):
    """Per vertex the frame of corner ``source`` (-1: no corner, or a zero tangent -> the fallback)."""
    frames = np.column_stack([fallback_tangent(normals), np.ones(len(normals))])
    has = source >= 0
    frames[has] = corner_frames[source[has]]
    bad = ~(np.linalg.norm(frames[:, :3], axis=1) > 0)
    if bad.any():
        frames[bad, :3] = fallback_tangent(normals[bad])
    return frames


def file_frames(mesh) -> np.ndarray:
    """(V, 4) the mesh's own TANGENT ("file"; see the contract)."""
    from meshbake.core.errors import InputError

    name = mesh.metadata.get("name", "low mesh")
    t = mesh.metadata.get("tangents")
    if t is None or len(t) != len(mesh.vertices) or "unwrap_vmapping" in mesh.metadata:
        why = "was unwrapped (its TANGENT no longer fits)" if t is not None else "has no TANGENT attribute"
        raise InputError(f"{name}: {why}; --tangents file needs a glTF low's own tangents (use mikktspace)")
    t = np.array(t, dtype=np.float64)
    lost = ~np.isfinite(t).all(axis=1)
    if lost.any():
        raise InputError(f"{name}: {int(lost.sum())} vertices (parts without TANGENT) have no tangent; "
                         "--tangents file needs TANGENT on every primitive (use mikktspace)")
    length = np.linalg.norm(t[:, :3], axis=1)
    bad = ~(length > 0)
    t[:, :3] /= np.where(bad, 1.0, length)[:, None]
    if bad.any():
        t[bad, :3] = fallback_tangent(np.asarray(mesh.vertex_normals, dtype=np.float64)[bad])
    t[:, 3] = np.where(t[:, 3] < 0, -1.0, 1.0)
    return t


def split_tangent_space(mesh: trimesh.Trimesh, method: str = "mikktspace"):
    """(new_mesh, vertex_map, frames): one frame per vertex, splitting vertices that need two."""
    if check_method(method) == "file":
        return mesh, np.arange(len(mesh.vertices)), file_frames(mesh)
    if check_method(method) == "lengyel":
        new, vertex_map = split_handedness(mesh)
        return new, vertex_map, tangents(new, "lengyel")
    from .mikktspace import first_equal

    faces = np.asarray(mesh.faces, dtype=np.int64)
    n_vertices = len(mesh.vertices)
    corner_frames = mikktspace_corners(mesh) + 0.0  # + 0 folds -0 into +0 for the bitwise keys
    vertex = faces.reshape(-1)
    same = first_equal(np.column_stack([vertex, corner_frames.view(np.int64)]))
    # Each (vertex, frame) class is one output vertex: the class of a vertex's first corner keeps
    # the vertex's index, the others are appended in corner order.
    first = _first_corner(vertex, n_vertices)
    leader = np.flatnonzero(same == np.arange(len(vertex)))
    extra = leader[first[vertex[leader]] != leader]
    index = np.empty(len(vertex), dtype=np.int64)
    index[first[first >= 0]] = np.flatnonzero(first >= 0)
    index[extra] = n_vertices + np.arange(len(extra))
    vertex_map = np.concatenate([np.arange(n_vertices), vertex[extra]])
    new = _copy_vertices(mesh, vertex_map, index[same].reshape(faces.shape))
    source = np.concatenate([first, extra])
    return new, vertex_map, _vertex_frames(corner_frames, source, np.asarray(new.vertex_normals, dtype=np.float64))


def _copy_vertices(mesh, vertex_map, faces):
    """A mesh on ``mesh.vertices[vertex_map]`` (normals and UVs copied exactly) with ``faces``."""
    import trimesh  # here, not at the top: the batch planner reads METHODS without trimesh

    normals = np.asarray(mesh.vertex_normals)[vertex_map]
    new = trimesh.Trimesh(vertices=np.asarray(mesh.vertices)[vertex_map], faces=faces,
                          visual=trimesh.visual.TextureVisuals(uv=_uv_of(mesh)[vertex_map]),
                          process=False, validate=False)
    new.vertex_normals = normals
    new.metadata.update(mesh.metadata)
    return new


def split_handedness(mesh: trimesh.Trimesh):
    """Duplicate vertices shared by mirrored and unmirrored UV triangles.

    Returns ``(new_mesh, vertex_map)`` with ``new.vertices == mesh.vertices[vertex_map]``;
    positions, normals and UVs are copied exactly, so the split is invisible
    except that each vertex now carries one handedness.
    """
    uv = _uv_of(mesh)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    _, _, det = face_derivatives(np.asarray(mesh.vertices, float), uv, faces)
    w = vertex_handedness(faces, det, len(mesh.vertices))
    face_sign = np.where(det < 0, -1.0, 1.0)
    clash = (w[faces] != face_sign[:, None]) & (det != 0)[:, None]
    vertex_map = np.arange(len(mesh.vertices))
    if clash.any():
        old = np.unique(faces[clash])
        new_index = np.full(len(mesh.vertices), -1)
        new_index[old] = len(mesh.vertices) + np.arange(len(old))
        faces = faces.copy()
        faces[clash] = new_index[faces[clash]]
        vertex_map = np.concatenate([vertex_map, old])
    return _copy_vertices(mesh, vertex_map, faces), vertex_map
