"""Vertex normals on arrays: shared positions, smooth normals, the directions bake rays leave in.

Contract
- ``position_groups(vertices)``: per vertex, the index of the group of
  vertices at exactly the same position (-0.0 equals 0.0).
- ``smooth_normals(vertices, faces)``: area-weighted vertex normals pooled
  over each shared position, so UV seams and triangle soups shade smooth.
- ``ray_normals(mesh, mode)``: "averaged" pools the low's vertex normals over
  shared positions (rays on both sides of a hard edge leave alike: no gaps);
  "mesh" uses them as they are.
- ``bounding_diagonal(*arrays)``: the diagonal of the arrays' bounding box.
"""

from __future__ import annotations

import numpy as np

from .interp import normalised, scatter_sum
from .modes import RAY_NORMAL_MODES


def ray_normals(mesh, mode: str = "averaged") -> np.ndarray:
    if mode not in RAY_NORMAL_MODES:
        raise ValueError(f"ray normals must be one of {RAY_NORMAL_MODES}, got {mode!r}")
    normals = np.asarray(mesh.vertex_normals, dtype=np.float64)
    if mode == "mesh":
        return normals
    return average_by_position(np.asarray(mesh.vertices), np.arange(len(normals)), normals)


def bounding_diagonal(*vertex_arrays) -> float:
    """Length of the diagonal of the bounding box of all given (N, 3) vertex arrays."""
    v = np.concatenate([np.asarray(a, dtype=np.float64) for a in vertex_arrays])
    return float(np.linalg.norm(np.ptp(v, axis=0)))


def position_groups(vertices: np.ndarray, return_first: bool = False):
    """Index of the group of vertices sharing one exact position, per vertex
    (and, with ``return_first``, the first vertex of each group)."""
    v = np.ascontiguousarray(vertices, dtype=np.float64) + 0.0  # + 0.0 folds -0.0 into 0.0
    bits = v.view(np.uint64)
    # A 64-bit hash of the exact bits sorts far faster than rows; collisions are checked. Each word is
    # folded (b ^ b >> 32) before it is multiplied: otherwise a sign bit only flips the product's top bit,
    # two sign flips cancel in the xor, and mirror-symmetric meshes collide by the million.
    folded = bits ^ (bits >> np.uint64(32))
    key = folded[:, 0] * np.uint64(0x9E3779B97F4A7C15) ^ folded[:, 1] * np.uint64(0xC2B2AE3D27D4EB4F) \
        ^ folded[:, 2] * np.uint64(0x165667B19E3779F9)
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    if not np.array_equal(bits[first[inverse]], bits):
        _, first, inverse = np.unique(v, axis=0, return_index=True, return_inverse=True)
        inverse = inverse.reshape(-1)
    return (inverse, first) if return_first else inverse


def smooth_normals(vertices: np.ndarray, faces: np.ndarray, group: np.ndarray | None = None) -> np.ndarray:
    """Area-weighted vertex normals, averaged over vertices that share a position."""
    tri = vertices[faces]
    face_n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # length = 2 * area
    return average_by_position(vertices, faces.reshape(-1), np.repeat(face_n, 3, axis=0), group)


def average_by_position(vertices: np.ndarray, vertex_ids: np.ndarray, vectors: np.ndarray,
                        group: np.ndarray | None = None) -> np.ndarray:
    """Sum ``vectors`` onto ``vertex_ids``, pool them per shared position, normalise."""
    group = position_groups(vertices) if group is None else group
    acc = scatter_sum(group[vertex_ids], vectors, group.max() + 1)
    # An isolated or degenerate vertex gets +z: any unit vector is fine there.
    return normalised(acc[group], axis=-1)
