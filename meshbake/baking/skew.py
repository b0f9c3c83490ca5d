"""Skew correction: ray directions that leave straight up from a face and bend only at its hard edges.

Contract
- Hard edge: an edge of the low (its ends matched by position) where the two
  faces' corner normals differ by more than ``HARD_DEGREES`` at either end
  (split normals at shared positions). A hard vertex: one whose own normal is
  more than ``HARD_DEGREES`` from the normal averaged over its position.
- ``plan_skew(low, normals, mode, band, size)`` -> a :class:`Skew`, or None
  when the rays stay as before: ``mode`` "off"; "auto" on a low without hard
  edges (smooth lows bake bit for bit as with "off").
- ``Skew.direction(face, bary, p, n_avg, n_side)``: the unit ray direction of
  channel-major samples. ``n_side`` is the face's own normal interpolated (the
  low's vertex normal at hard vertices, the averaged one elsewhere), ``n_avg``
  the averaged one. Direction = normalise(lerp(n_side, n_avg, w)).
  "auto": w = 1 - smoothstep(0, band, s), s = the sample's distance (object
  units) to the nearest hard edge of its face or of the faces sharing a smooth
  edge with it (so the two triangles of a quad agree); band = the base ray
  distance (the auto one before details are added, or the one given). At the
  edge both sides use the averaged normal (seamless), from one band in they
  leave along the face's own normal (details land straight above the face).
  The bake reads this rule through a :class:`SkewLattice`: made once per
  bake, the rule's exact directions at the vertices of a triangular lattice
  over each face with a hard edge in reach (CELLS_PER_BAND cells across a
  band), a sample taking its cell's linear interpolation, renormalised
  (within 0.5 deg of the rule at the 99th percentile, tested): a lookup per
  sample instead of a distance to every hard edge.
- "MAP.png": w = the map's grey value (0 = face normal, 1 = averaged) at the
  texel of the sample's UV (wrapped into [0, 1]); the map must be greyscale
  (L, I;16, I, or RGB(A) with equal channels) and exactly the bake's size:
  ``InputError`` naming the file otherwise, before anything is cast or written.
- With a cage there is no skew: the cage gives the directions.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from meshbake.core.errors import InputError
from meshbake.mesh.interp import CornerTable, dot, normalised, rows
from meshbake.mesh.normals import position_groups

HARD_DEGREES = 1.0
_COS = np.cos(np.radians(HARD_DEGREES))


def side_normals(low, averaged) -> np.ndarray:
    """Per vertex: its own normal where it is hard, the averaged one elsewhere."""
    own = np.asarray(low.vertex_normals, dtype=np.float64)
    smooth = np.sum(own * averaged, axis=1) >= _COS
    return np.where(smooth[:, None], averaged, own)


def hard_edges(faces, vertices, vertex_normals):
    """(hard (F, 3) bool: face edge k (corner k -> k+1) is hard, neighbour (F, 3): the face across a smooth
    edge, -1 if none)."""
    faces = np.asarray(faces)
    group = position_groups(vertices)
    va, vb = faces, np.roll(faces, -1, axis=1)
    ga, gb = group[va].ravel(), group[vb].ravel()
    swap = ga > gb
    lo, hi = np.where(swap, gb, ga), np.where(swap, ga, gb)
    na = np.where(swap[:, None], vertex_normals[vb.ravel()], vertex_normals[va.ravel()])
    nb = np.where(swap[:, None], vertex_normals[va.ravel()], vertex_normals[vb.ravel()])
    key = lo.astype(np.int64) * (int(group.max()) + 1) + hi
    order = np.argsort(key, kind="stable")
    k = key[order]
    start = np.r_[True, k[1:] != k[:-1]]
    first = order[np.maximum.accumulate(np.where(start, np.arange(len(k)), 0))]  # the key's first face-edge
    differ = (np.sum(na[order] * na[first], axis=1) < _COS) | (np.sum(nb[order] * nb[first], axis=1) < _COS)
    run = np.cumsum(start) - 1
    hard_key = np.bincount(run, weights=differ, minlength=run[-1] + 1) > 0 if len(k) else np.zeros(0, bool)
    hard = np.zeros(len(key), dtype=bool)
    hard[order] = hard_key[run]
    neighbour = np.full(len(key), -1, dtype=np.int64)
    pair = np.flatnonzero(~start[1:] & ~hard[order][1:])  # consecutive face-edges of one smooth key
    a, b = order[pair], order[pair + 1]
    neighbour[a], neighbour[b] = b // 3, a // 3
    return hard.reshape(-1, 3), neighbour.reshape(-1, 3)


def _segments(faces, vertices, hard, neighbour):
    """Per face, the hard edges of itself and its smooth neighbours: (F, K, 3) starts, unit directions, (F, K)
    lengths and mask; and (F, 3) the altitude over each own edge that is hard or leads to a hard one (else inf)."""
    faces = np.asarray(faces)
    n_faces = len(faces)
    candidates = np.concatenate([np.arange(n_faces)[:, None], neighbour], axis=1)  # (F, 4)
    ok = candidates >= 0
    cand = np.where(ok, candidates, 0)
    mask = (hard[cand] & ok[:, :, None]).reshape(n_faces, -1)  # (F, 12)
    ends_a = vertices[faces[cand]].reshape(n_faces, -1, 3)
    ends_b = vertices[np.roll(faces, -1, axis=1)[cand]].reshape(n_faces, -1, 3)
    k = max(int(mask.sum(axis=1).max()) if n_faces else 0, 1)
    order = np.argsort(~mask, axis=1, kind="stable")[:, :k]  # hard slots first
    a = np.take_along_axis(ends_a, order[:, :, None], axis=1)
    span = np.take_along_axis(ends_b, order[:, :, None], axis=1) - a
    length = np.linalg.norm(span, axis=2)
    e = span / np.maximum(length, 1e-30)[:, :, None]
    tri = vertices[faces]
    double_area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    edge_len = np.linalg.norm(np.roll(tri, -1, axis=1) - tri, axis=2)  # edge k: corner k -> k + 1
    leads = hard | (np.where(neighbour >= 0, hard.any(axis=1)[np.maximum(neighbour, 0)], False))
    reach = np.where(leads, double_area[:, None] / np.maximum(edge_len, 1e-30), np.inf)
    def channel_major(x):  # (F, K, 3) -> (K, 3, F)
        return np.ascontiguousarray(np.moveaxis(x, 0, -1), dtype=np.float32)

    mask = np.take_along_axis(mask, order, axis=1)
    # reach by bary column: corner c faces edge c + 1 (corners c + 1 -> c + 2).
    return (channel_major(a), channel_major(e), np.ascontiguousarray(length.T, dtype=np.float32),
            np.ascontiguousarray(mask.T)), np.ascontiguousarray(np.roll(reach, -1, axis=1), dtype=np.float32)


class Skew:
    """Ray directions of samples (see the module contract)."""

    def __init__(self, low, band: float, segments=None, weights=None, reach=None):
        self.band = float(band)
        self.segments = segments
        self.reach = reach  # (F, 3): altitude of corner k+2 over edge k where a hard edge may lie beyond, else inf
        self.weights = weights  # (H, W) float32 in [0, 1]: a painted skew map
        self.uv = None if weights is None else np.asarray(low.visual.uv, dtype=np.float64)
        self.faces = np.asarray(low.faces)

    def weight(self, face, bary, p):
        """(indices of the samples with w > 0, their w)."""
        if self.weights is not None:
            w = self._painted(face, bary)
            near = np.flatnonzero(w > 0)
            return near, w[near]
        b = np.asarray(bary, dtype=np.float32)
        # A lower bound of the distance to any hard edge in reach: to the own face's edges that are hard or lead
        # to a face with hard edges (a corner's bary x its altitude over the opposite edge). Most samples stop here.
        r = rows(self.reach, face)
        bound = np.minimum(np.minimum(b[:, 0] * r[:, 0], b[:, 1] * r[:, 1]), b[:, 2] * r[:, 2])
        near = np.flatnonzero(bound < self.band)
        return near, self._near(face[near], p[:, near])

    def _near(self, face, p):
        starts, dirs, lengths, masks = self.segments  # (K, 3, F), (K, 3, F), (K, F), (K, F)
        best = np.full(len(face), np.inf, dtype=np.float32)
        for a, e, length, mask in zip(starts, dirs, lengths, masks):
            r = p - a.take(face, axis=1, mode="clip")
            along = dot(r, e.take(face, axis=1, mode="clip"))
            t = np.minimum(np.maximum(along, 0.0), rows(length, face))
            gap2 = dot(r, r) - 2.0 * t * along + t * t
            gap2[~rows(mask, face)] = np.inf
            np.minimum(best, gap2, out=best, casting="unsafe")
        x = np.clip(np.sqrt(np.maximum(best, 0.0)) / self.band, 0.0, 1.0)
        return (1.0 - x * x * (3.0 - 2.0 * x)).astype(np.float32)

    def _painted(self, face, bary):
        uv = np.einsum("nk,nkc->nc", np.asarray(bary, dtype=np.float64), self.uv[self.faces[face]])
        h, w = self.weights.shape
        uv = np.mod(uv, 1.0)
        col = np.clip((uv[:, 0] * w).astype(np.int64), 0, w - 1)
        row = np.clip(((1.0 - uv[:, 1]) * h).astype(np.int64), 0, h - 1)
        return self.weights[row, col]

    def direction(self, face, bary, p, n_avg, side):
        """Unit ray directions (3, N); ``side`` the interpolated side normals, not yet normalised."""
        near, w = self.weight(face, bary, p)
        out = normalised(side)  # a new array: the bent ones are written into it
        if len(near):
            bent = out.take(near, axis=1, mode="clip")
            bent += w * (n_avg.take(near, axis=1, mode="clip") - bent)
            out[:, near] = normalised(bent)
        return out


CELLS_PER_BAND = 8  # lattice cells across one band
MAX_LATTICE = 128  # lattice side per face at most
LATTICE_BUDGET = 2_000_000  # lattice vertices per bake at most (12 bytes each): beyond, every side shrinks


class SkewLattice:
    """``--skew auto``'s directions, made once per bake on a triangular lattice over each face and interpolated
    per sample: the per-sample cost is a lookup, not a distance to every hard edge.

    A face with a hard edge in reach (``Skew.reach`` finite) gets a lattice of side L (L^2 cells, the face cut
    in its barycentric coordinates: vertex (i, j) at b1 = i / L, b2 = j / L) fine enough for CELLS_PER_BAND
    cells across a band; any other face is its own cell (L = 1: its corners). At each lattice vertex the
    direction is the exact one (:meth:`Skew.direction`); a sample takes the linear interpolation of its cell's
    three and renormalises. Beyond the band every vertex holds its side normal, so there the direction is what
    the rays had without skew; at the hard edge every vertex holds the averaged normal on both sides.
    """

    def __init__(self, skew: Skew, low, averaged, side):
        faces = np.asarray(low.faces)
        vertices = np.asarray(low.vertices, dtype=np.float64)
        tri = vertices[faces]
        edge = np.linalg.norm(np.roll(tri, -1, axis=1) - tri, axis=2)
        # the lattice's spacing across a band is at most the face's largest altitude over L
        altitude = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1) / np.maximum(
            edge.min(axis=1), 1e-30)
        del tri
        near = np.isfinite(skew.reach).any(axis=1)
        side_cells = np.ceil(altitude * CELLS_PER_BAND / skew.band)
        side_cells = np.where(near, np.clip(side_cells, 1, MAX_LATTICE), 1)
        total = float(((side_cells + 1) * (side_cells + 2) / 2).sum())
        if total > LATTICE_BUDGET:
            side_cells = np.maximum(np.floor(side_cells * np.sqrt(LATTICE_BUDGET / total)), 1)
        self.side = side_cells.astype(np.int64)
        count = (self.side + 1) * (self.side + 2) // 2
        self.offset = np.concatenate([[0], np.cumsum(count)[:-1]]).astype(np.int64)
        face, bary = _lattice_points(self.side, count)
        at = CornerTable(faces, p=vertices, a=averaged, s=side).at(face, bary)
        d = skew.direction(face, bary, at["p"], normalised(at["a"]), at["s"])  # the exact rule at each vertex
        self.directions = np.ascontiguousarray(d, dtype=np.float32)  # (3, lattice vertices)
        self.cell = np.column_stack([self.side, self.offset]).astype(np.float32)  # per face: side, first vertex

    @property
    def vertices(self) -> int:
        return self.directions.shape[1]

    def direction(self, face, bary):
        """(3, N) unit ray directions of channel-major samples on ``face`` at ``bary`` ((N, 3))."""
        b = np.asarray(bary, dtype=np.float32)
        cell = rows(self.cell, face)  # (N, 2): lattice side, first vertex
        side, start = cell[:, 0], cell[:, 1]
        last = side - 1
        x, y = b[:, 1] * side, b[:, 2] * side
        i = np.floor(x)
        np.minimum(i, last, out=i)
        np.maximum(i, 0, out=i)
        j = np.floor(y)
        last -= i
        np.minimum(j, last, out=j)
        np.maximum(j, 0, out=j)
        fx, fy = x - i, y - j
        rest = 1 - fx - fy
        # the cell's upper triangle, corners (i + 1, j + 1), (i + 1, j), (i, j + 1): where the point is past the
        # cell's diagonal and the cell has one (not on the lattice's last row: i + j < side - 1)
        up = ((rest < 0) & (j < last)).astype(np.float32)
        rest *= up
        w1 = fx + rest  # (i + 1, j): fx below the diagonal, 1 - fy above
        w2 = fy + rest  # (i, j + 1): fy below, 1 - fx above
        # Vertex (i, j) of a face's lattice: row i holds side + 1 - i vertices (float32 is exact here: the
        # lattice has fewer than 2^24 vertices).
        width = side + 1 - i  # row i's vertices
        v00 = start + i * (width + 0.5 * (i + 1)) + j  # start + i (side + 1) - i (i - 1) / 2 + j
        v10 = v00 + width
        corner = v00 + up * (v10 + 1 - v00)
        d = self.directions
        w0 = 1 - w1 - w2
        out = d.take(corner.astype(np.int64), axis=1, mode="clip") * w0
        out += d.take(v10.astype(np.int64), axis=1, mode="clip") * w1
        out += d.take(v00.astype(np.int64) + 1, axis=1, mode="clip") * w2
        return normalised(out)


def _lattice_points(side, count):
    """(face (M,), barycentrics (M, 3)) of every lattice vertex, face by face, row i then column j."""
    face = np.repeat(np.arange(len(side)), count)
    local = np.arange(len(face)) - np.repeat(np.cumsum(count) - count, count)
    i, j = np.empty(len(face), dtype=np.int64), np.empty(len(face), dtype=np.int64)
    s = side[face]
    for n in np.unique(side):  # few sides: one (i, j) template each
        ti, tj = np.nonzero(np.add.outer(np.arange(n + 1), np.arange(n + 1)) <= n)  # row-major, j fastest
        on = np.flatnonzero(s == n)
        i[on], j[on] = ti[local[on]], tj[local[on]]
    b1, b2 = (i / s).astype(np.float32), (j / s).astype(np.float32)
    return face, np.stack([1.0 - b1 - b2, b1, b2]).T  # (M, 3) over (3, M): each barycentric one row


def load_skew_map(path, size) -> np.ndarray:
    """The painted skew map as (H, W) float32 in [0, 1]; InputError naming the file otherwise."""
    from PIL import Image

    try:
        with Image.open(path) as im:
            im.load()
            mode, image = im.mode, im
            arr = np.asarray(image)
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: cannot read the skew map ({exc})") from None
    if mode in ("L", "LA"):
        grey = arr[..., 0] if arr.ndim == 3 else arr
        grey = grey.astype(np.float32) / 255.0
    elif mode.startswith("I"):
        grey = arr.astype(np.float32) / (65535.0 if arr.max(initial=0) > 255 or mode == "I;16" else 255.0)
    elif mode in ("RGB", "RGBA") and np.array_equal(arr[..., 0], arr[..., 1]) and np.array_equal(arr[..., 0],
                                                                                                   arr[..., 2]):
        grey = arr[..., 0].astype(np.float32) / 255.0
    else:
        raise InputError(f"{path}: the skew map must be greyscale (0 = face normal, 1 = averaged), got {mode}")
    width, height = size
    if grey.shape != (height, width):
        raise InputError(f"{path}: the skew map is {grey.shape[1]}x{grey.shape[0]}, the bake is {width}x{height}; "
                         "paint it at the map size")
    return np.clip(grey, 0.0, 1.0)


def plan_skew(low, averaged, mode: str, band: float, size):
    """A Skew for this low, or None when the rays stay as they were (see the module contract)."""
    if mode == "off":
        return None
    if mode != "auto":
        if not Path(mode).is_file():
            raise InputError(f"{mode}: no such skew map")
        return Skew(low, band, weights=load_skew_map(mode, size))
    vertices = np.asarray(low.vertices, dtype=np.float64)
    hard, neighbour = hard_edges(low.faces, vertices, np.asarray(low.vertex_normals, dtype=np.float64))
    if not hard.any():
        return None
    segments, reach = _segments(low.faces, vertices, hard, neighbour)
    return Skew(low, max(band, 1e-12), segments=segments, reach=reach)


def skewed(a, skew, face, bary):
    """Replace a["n"] (channel-major) by the skewed direction; a["m"] holds the side normals (painted maps)."""
    if isinstance(skew, SkewLattice):
        a["n"] = skew.direction(face, bary)
    else:
        a["n"] = skew.direction(face, bary, a["p"], a["n"], a.pop("m"))
    return a

