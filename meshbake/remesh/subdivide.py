"""Subdivide a triangle mesh with UVs: midpoint (flat) or Loop (smooth).

Contract
- ``subdivide(vertices, faces, uv, levels, scheme)`` -> (vertices, faces, uv):
  each level splits every triangle into four at its edge midpoints.
  UVs are interpolated linearly per face corner, so UV seams stay seams; ``uv``
  may carry any number of columns (displacement carries its directions there).
- "midpoint" keeps every new vertex on the original facets (the surface a
  height map baked from those facets measures from).
- "loop" moves vertices by Loop's rules (Warren's weights; boundary edges
  follow the cubic B-spline rule) computed on the mesh welded by position, so
  seams do not tear; the surface becomes smooth and shrinks. UVs are still
  interpolated linearly.
- Vertices that share a position before subdivision produce new vertices
  that share a position after it (the midpoint of an edge is computed the
  same way from either side), so welding by position stays exact.
- ``levels_for_edge_length(vertices, faces, max_edge)`` -> levels needed so
  that no edge is longer than ``max_edge`` (each level halves every edge).
"""

from __future__ import annotations

import numpy as np
from scipy import sparse

from meshbake.mesh.normals import position_groups

SCHEMES = ("midpoint", "loop")


def _edges(faces):
    """Unique undirected edges and, per face corner edge (01, 12, 20), its edge index."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e.sort(axis=1)
    n = np.int64(e.max() + 1)
    keys, inverse = np.unique(e[:, 0] * n + e[:, 1], return_inverse=True)  # 1-D sort: fast
    unique = np.column_stack([keys // n, keys % n])
    return unique, inverse.reshape(3, -1).T


def _split_faces(faces, edge_of, n_vertices):
    m = edge_of + n_vertices  # new vertex index of each edge midpoint
    a, b, c = faces.T
    ab, bc, ca = m.T
    return np.concatenate([np.column_stack([a, ab, ca]), np.column_stack([ab, b, bc]),
                           np.column_stack([ca, bc, c]), np.column_stack([ab, bc, ca])])


def midpoint_level(vertices, faces, uv):
    edges, edge_of = _edges(faces)
    # (a + b) / 2 with a < b by index: the same float on both sides of a shared edge.
    new_v = np.concatenate([vertices, 0.5 * (vertices[edges[:, 0]] + vertices[edges[:, 1]])])
    new_uv = None if uv is None else np.concatenate([uv, 0.5 * (uv[edges[:, 0]] + uv[edges[:, 1]])])
    return new_v, _split_faces(faces, edge_of, len(vertices)), new_uv, edges


def loop_positions(vertices, faces, edges_split):
    """Loop-subdivided positions for the old vertices and the edge midpoints, welded by position."""
    group, first = position_groups(vertices, return_first=True)
    n = len(first)
    wf = group[faces]
    we = np.concatenate([wf[:, [0, 1]], wf[:, [1, 2]], wf[:, [2, 0]]])
    opposite = np.concatenate([wf[:, 2], wf[:, 0], wf[:, 1]])
    we.sort(axis=1)
    uniq, inv, count = np.unique(we, axis=0, return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)
    p = vertices[first]
    # Odd (edge) vertices: 3/8 (a + b) + 1/8 (c + d), or (a + b) / 2 on a boundary.
    opp_sum = np.zeros((len(uniq), 3))
    np.add.at(opp_sum, inv, p[opposite])
    interior_edge = count == 2
    odd = 0.5 * (p[uniq[:, 0]] + p[uniq[:, 1]])
    odd[interior_edge] = 0.375 * (p[uniq[interior_edge, 0]] + p[uniq[interior_edge, 1]]) + 0.125 * opp_sum[interior_edge]
    # Even (old) vertices: Warren's beta over the one-ring; boundary: 3/4 v + 1/8 (two boundary neighbours).
    adj = sparse.coo_matrix((np.ones(2 * len(uniq)), (np.r_[uniq[:, 0], uniq[:, 1]], np.r_[uniq[:, 1], uniq[:, 0]])),
                            shape=(n, n)).tocsr()
    valence = np.asarray(adj.sum(axis=1)).ravel()
    beta = np.where(valence > 3, 3.0 / (8.0 * np.maximum(valence, 1)), 3.0 / 16.0)
    even = (1 - valence * beta)[:, None] * p + beta[:, None] * (adj @ p)
    b_edges = uniq[count == 1]
    if len(b_edges):
        badj = sparse.coo_matrix((np.ones(2 * len(b_edges)), (np.r_[b_edges[:, 0], b_edges[:, 1]],
                                  np.r_[b_edges[:, 1], b_edges[:, 0]])), shape=(n, n)).tocsr()
        on_b = np.asarray(badj.sum(axis=1)).ravel() > 0
        even[on_b] = 0.75 * p[on_b] + 0.125 * (badj @ p)[on_b]
    # Map back to split vertices: old vertices by group, edge midpoints by their welded edge.
    e_w = np.sort(group[edges_split], axis=1)
    idx = _row_lookup(uniq, e_w)
    return np.concatenate([even[group], odd[idx]])


def _row_lookup(table, rows):
    """Index of each row of ``rows`` in the sorted unique (k, 2) int ``table``."""
    key_t = table[:, 0].astype(np.int64) * (table[:, 1].max() + 1) + table[:, 1]
    key_r = rows[:, 0].astype(np.int64) * (table[:, 1].max() + 1) + rows[:, 1]
    order = np.argsort(key_t)
    return order[np.searchsorted(key_t[order], key_r)]


def subdivide(vertices, faces, uv=None, levels=1, scheme="midpoint"):
    if scheme not in SCHEMES:
        raise ValueError(f"scheme must be midpoint or loop, got {scheme!r}")
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    t = None if uv is None else np.asarray(uv, dtype=np.float64)
    for _ in range(int(levels)):
        new_v, new_f, new_t, edges = midpoint_level(v, f, t)
        if scheme == "loop":
            new_v = loop_positions(v, f, edges)
        v, f, t = new_v, new_f, new_t
    return v, f, t


def levels_for_edge_length(vertices, faces, max_edge: float) -> int:
    edges, _ = _edges(np.asarray(faces))
    longest = float(np.linalg.norm(vertices[edges[:, 0]] - vertices[edges[:, 1]], axis=1).max())
    if longest <= max_edge:
        return 0
    return int(np.ceil(np.log2(longest / max_edge)))
