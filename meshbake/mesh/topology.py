"""Topology of a triangle mesh from its face indices: manifoldness, Euler characteristic, genus.

Contract
- ``describe(faces) -> Topology``; ``faces`` is (F, 3) integer indices into
  welded vertices (vertices that share a position must share an index,
  otherwise every UV seam counts as a border). Only referenced vertices
  count. Faces must not be degenerate (``clean_faces`` drops those).
- ``Topology`` fields: ``vertices``, ``edges``, ``faces``, ``components``
  (connected through shared vertices), ``euler`` (V - E + F),
  ``boundary_edges`` (used by one face), ``nonmanifold_edges`` (by more than
  two), ``misoriented_edges`` (two faces walking it the same way),
  ``pinched_vertices`` (whose faces form more than one fan) and
  ``boundary_loops``. ``closed_manifold`` is True for a watertight,
  consistently wound, edge- and vertex-manifold mesh; ``genus`` is the sum of
  the genera of the components of an orientable manifold,
  (2 C - chi - B) / 2.
- ``signature`` is what a decimation must not change: components, Euler
  characteristic and boundary loops, with the manifold flags.
- ``clean_faces(faces, repeats=True) -> faces`` drops faces with a repeated
  index and (``repeats``) repeated faces (the same three vertices, any order).
- All arrays in, numbers out; no Python loop over faces or vertices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import connected_components


@dataclass(frozen=True)
class Topology:
    vertices: int
    edges: int
    faces: int
    components: int
    euler: int
    boundary_edges: int
    nonmanifold_edges: int
    misoriented_edges: int
    pinched_vertices: int
    boundary_loops: int

    @property
    def manifold(self) -> bool:
        return self.nonmanifold_edges == 0 and self.misoriented_edges == 0 and self.pinched_vertices == 0

    @property
    def closed_manifold(self) -> bool:
        return self.manifold and self.boundary_edges == 0

    @property
    def genus(self) -> int | None:
        if not self.manifold:
            return None
        return (2 * self.components - self.euler - self.boundary_loops) // 2

    @property
    def signature(self) -> tuple:
        return (self.manifold, self.closed_manifold, self.components, self.euler, self.boundary_loops)

    def summary(self) -> str:
        kind = "closed manifold" if self.closed_manifold else "manifold with borders" if self.manifold \
            else "non-manifold"
        return f"{kind}, {self.components} component(s), genus {self.genus}, {self.boundary_loops} border loop(s)"


def clean_faces(faces: np.ndarray, repeats: bool = True) -> np.ndarray:
    """Faces without a repeated index, each set of three vertices once (first kept, order kept)."""
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    ok = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 2] != faces[:, 0])
    faces = faces[ok] if not ok.all() else faces
    if not repeats:
        return faces
    lo, hi = faces.min(axis=1), faces.max(axis=1)
    tri = np.column_stack([lo, faces.sum(axis=1) - lo - hi, hi]).astype(np.uint64)  # sorted rows, fast
    # A hash of the sorted triple finds the usual case (no repeats) with a 1-D sort; rows only if needed.
    key = tri[:, 0] * np.uint64(0x9E3779B97F4A7C15) ^ tri[:, 1] * np.uint64(0xC2B2AE3D27D4EB4F) \
        ^ tri[:, 2] * np.uint64(0x165667B19E3779F9)
    key = np.sort(key)  # np.unique is far slower than a sort here (numpy 2.4)
    if not (key[1:] == key[:-1]).any():
        return faces
    _, first = np.unique(tri, axis=0, return_index=True)
    return faces[np.sort(first)]


def _components(n: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    graph = sparse.coo_matrix((np.ones(len(a), dtype=np.int8), (a, b)), shape=(n, n))
    return connected_components(graph, directed=False)[1]


def describe(faces: np.ndarray, pinches: bool = True) -> Topology:
    """The topology of ``faces``; ``pinches=False`` skips the costliest part (pinched vertices
    are then reported as 0)."""
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    used = np.zeros(int(faces.max(initial=-1)) + 1, dtype=bool)
    used[faces] = True
    if not used.all():
        faces = (np.cumsum(used) - 1)[faces]  # renumber the referenced vertices 0 .. V-1
    nv, nf = int(used.sum()), len(faces)
    # Half-edge h = 3 f + k runs from vertex a[h] (corner h) to vertex b[h] (corner _next(h)).
    a = faces.reshape(-1)
    b = faces[:, [1, 2, 0]].reshape(-1)
    edge = np.sort(np.minimum(a, b) * nv + np.maximum(a, b))  # sorts, not argsorts: half the time
    start = np.flatnonzero(np.r_[True, edge[1:] != edge[:-1]])
    count = np.diff(np.r_[start, len(edge)])
    # Two faces walking an edge the same way repeat a directed half-edge.
    directed = np.sort(a * nv + b)
    misoriented = int(np.count_nonzero(directed[1:] == directed[:-1]))
    pinched = _pinched(nv, nf, a, b) if pinches and misoriented == 0 else 0
    # Two edges per face connect its three vertices: enough for the components.
    label = _components(nv, faces[:, :2].reshape(-1), faces[:, 1:].reshape(-1))
    border = edge[start[count == 1]]
    return Topology(vertices=nv, edges=len(start), faces=nf, components=int(label.max(initial=-1) + 1),
                    euler=nv - len(start) + nf, boundary_edges=len(border),
                    nonmanifold_edges=int(np.count_nonzero(count > 2)), misoriented_edges=misoriented,
                    pinched_vertices=pinched, boundary_loops=_loops(nv, border // nv, border % nv))


def _next(h):
    return h + np.where(h % 3 == 2, -2, 1)


def _pinched(nv, nf, a, b) -> int:
    """Vertices whose corners fall in more than one fan (corners linked across shared edges)."""
    key = np.minimum(a, b) * nv + np.maximum(a, b)
    order = np.argsort(key)
    key = key[order]
    start = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    two = start[np.diff(np.r_[start, len(key)]) == 2]
    h1, h2 = order[two], order[two + 1]  # the two (opposite) half-edges of each manifold edge
    # Vertex a of h1 is vertex b of h2 and the reverse: link those corners.
    fans = _components(3 * nf, np.concatenate([h1, _next(h1)]), np.concatenate([_next(h2), h2]))
    first_fan = np.empty(nv, dtype=np.int64)
    first_fan[a] = fans
    return int(np.count_nonzero(np.bincount(a[fans != first_fan[a]], minlength=nv)))


def _loops(nv: int, a: np.ndarray, b: np.ndarray) -> int:
    """Connected groups of border edges (one per border loop on a manifold)."""
    if len(a) == 0:
        return 0
    label = _components(nv, a, b)
    return len(np.unique(label[np.concatenate([a, b])]))
