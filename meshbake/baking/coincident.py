"""Re-projection: low faces that are the high's own triangles take their hit from that triangle, no ray cast.

Contract
- A low face *coincides* with a high face when each of its three corners lies
  within ``TOLERANCE`` (1e-5 of the larger bounding-box diagonal) of that high
  face's corners, in the same winding (any rotation of the corners); corners
  of the low at one place are exact copies (as a file's split vertices are). This is
  the case of a re-unwrap, a repacked atlas or a re-export of the same
  triangles; a LOD's faces (moved corners) do not coincide and are baked by rays.
- Matching is tried only when one of ``PROBES`` low faces spread over the low has its three corners
  on high vertices (a re-projection has them all; a low of its own none), so a usual bake pays no hashing.
- ``match_faces(low_vertices, low_faces, high_vertices, high_faces)`` ->
  :class:`Coincident` or None (no low face coincides): ``face`` (F_low,) the
  high face or -1; ``corner`` (F_low, 3): low corner k is high corner
  ``corner[f, k]``. High faces of exactly the same corners and winding (a
  duplicated layer) match the first of them; a two-sided card's back faces
  (reversed winding) match their own side.
- ``Coincident.hits(low_face, bary)`` -> (high face (N,), high bary (N, 3)):
  the same surface point on the matched face (-1 where the low face has no
  match). In the bake (:mod:`meshbake.baking.bands`) those samples are hits
  at height 0 and cast no ray; the rest cast as usual. So a re-projection
  equals sampling the high at the same surface points, which rays cannot
  promise where two sides of a card share their place (both hit at the same
  t, and the back-face rule cannot tell them apart).
- ``restrict(groups)``: matches into a high face outside the low face's bake
  group are dropped (those samples cast rays in their group's scene).
- The report: ``coincident_faces`` (fraction of low faces matched);
  ``ray_distance_source`` is "coincident" when every low face matched (no ray
  was cast and the ray distance is unused), else as without this.
- The ``reproject`` option ("auto" (default): as above; "off": rays everywhere).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TOLERANCE = 1e-5


@dataclass
class Coincident:
    face: np.ndarray  # (F_low,) int64 high face or -1
    corner: np.ndarray  # (F_low, 3) int8 high corner of each low corner

    @property
    def fraction(self) -> float:
        return float(np.mean(self.face >= 0)) if len(self.face) else 0.0

    def hits(self, low_face, bary):
        """(high face (N,), high barycentrics (N, 3)) of samples on ``low_face`` at ``bary`` (N, 3)."""
        face = self.face[low_face]
        out = np.empty_like(bary)
        rows = np.arange(len(low_face))[:, None]
        out[rows, self.corner[low_face]] = bary  # low corner k -> high corner corner[f, k]
        return face, out

    def restrict(self, groups) -> None:
        """Drop matches into high faces outside the low face's bake group."""
        for g, high_faces in enumerate(groups.high_faces):
            if high_faces is None:
                continue
            low = np.flatnonzero((groups.low_group == g) & (self.face >= 0))
            self.face[low[~np.isin(self.face[low], high_faces)]] = -1
        self.face[groups.low_group < 0] = -1


def _diagonal(v) -> float:
    return float(np.linalg.norm(v.max(axis=0) - v.min(axis=0))) if len(v) else 0.0


def _row_ids(rows):
    """One id per distinct row of ``rows`` (N, 3), equal rows the same id (a lexsort: no row-wise np.unique)."""
    order = np.lexsort(rows.T[::-1])
    ordered = rows[order]
    ids = np.empty(len(rows), dtype=np.int64)
    ids[order] = np.concatenate([[0], np.cumsum(np.any(ordered[1:] != ordered[:-1], axis=1))])
    return ids


def _position_ids(low_vertices, high_vertices, tol):
    """(low ids (V_low,), high ids (V_high,)): one id per distinct low position; a high vertex takes the id of
    the nearest low position within ``tol`` (-1 if none). The tree is the low's, usually the smaller mesh:
    a LOD against a dense high costs one query per high vertex into a small tree."""
    from scipy.spatial import cKDTree

    low_ids = _row_ids(low_vertices)
    first = np.full(int(low_ids.max()) + 1, -1, dtype=np.int64)
    first[low_ids[::-1]] = np.arange(len(low_ids))[::-1]  # a vertex at each distinct position
    dist, nearest = cKDTree(low_vertices[first], balanced_tree=False, compact_nodes=False).query(
        high_vertices, distance_upper_bound=tol)
    return low_ids, np.where(np.isfinite(dist), np.minimum(nearest, len(first) - 1), -1)


def _canonical(ids):
    """(the corner ids rotated so the smallest is first, the rotation r: canonical slot j is corner (j + r) % 3)."""
    r = np.argmin(ids, axis=1)
    order = (r[:, None] + np.arange(3)) % 3
    return np.take_along_axis(ids, order, axis=1), r


PROBES = 8  # low faces looked for among the high's before matching: a re-projection has them all


def _some_face_coincides(low_vertices, low_faces, high_vertices, tol) -> bool:
    """Whether one of ``PROBES`` low faces, spread over the low, has all three corners on high vertices."""
    pick = np.linspace(0, len(low_faces) - 1, min(PROBES, len(low_faces))).astype(np.int64)
    corners = low_vertices[low_faces[pick].reshape(-1)].astype(np.float32)  # (3P, 3)
    found = np.zeros(len(corners), dtype=bool)
    high = np.asarray(high_vertices, dtype=np.float32)
    for start in range(0, len(high), 1 << 16):
        h = high[start:start + (1 << 16)]
        near = np.abs(h[None, :, 0] - corners[:, None, 0]) <= tol  # one axis at a time: bool temporaries
        near &= np.abs(h[None, :, 1] - corners[:, None, 1]) <= tol
        near &= np.abs(h[None, :, 2] - corners[:, None, 2]) <= tol
        found |= near.any(axis=1)
        if found.reshape(-1, 3).all(axis=1).any():
            return True
    return False


def match_faces(low_vertices, low_faces, high_vertices, high_faces) -> Coincident | None:
    """The coincident faces (see the module contract), or None when none coincide."""
    low_vertices = np.asarray(low_vertices, dtype=np.float64)
    high_vertices = np.asarray(high_vertices, dtype=np.float64)
    low_faces, high_faces = np.asarray(low_faces, np.int64), np.asarray(high_faces, np.int64)
    if not len(low_faces) or not len(high_faces):
        return None
    tol = TOLERANCE * max(_diagonal(low_vertices), _diagonal(high_vertices), 1e-30)
    if not _some_face_coincides(low_vertices, low_faces, high_vertices, 2 * tol):
        return None  # a low of its own (the usual bake): no hashing of the whole high
    low_ids, high_ids = _position_ids(low_vertices, high_vertices, tol)
    lk, lr = _canonical(low_ids[low_faces])
    ok = (lk[:, 0] != lk[:, 1]) & (lk[:, 1] != lk[:, 2]) & (lk[:, 0] != lk[:, 2])
    if not ok.any():
        return None
    # Only the high faces whose corners are all at low corners can match.
    candidates = np.flatnonzero((high_ids[high_faces] >= 0).all(axis=1))
    if not len(candidates):
        return None
    hk, hr = _canonical(high_ids[high_faces[candidates]])
    # One integer per key (rows ranked together), then a sorted search of the low keys among the high ones.
    rank = _row_ids(np.concatenate([hk, lk]))
    hkey, lkey = rank[:len(hk)], rank[len(hk):]
    order = np.argsort(hkey, kind="stable")  # stable: duplicates match the first
    pos = np.clip(np.searchsorted(hkey[order], lkey), 0, len(order) - 1)
    found = ok & (hkey[order][pos] == lkey)
    if not found.any():
        return None
    at = order[pos]
    face = np.where(found, candidates[at], -1)
    corner = ((np.arange(3)[None] - lr[:, None]) % 3 + hr[at][:, None]) % 3
    return Coincident(face=face.astype(np.int64), corner=corner.astype(np.int8))
