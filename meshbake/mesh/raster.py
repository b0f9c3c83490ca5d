"""Rasterise a mesh's UV triangles into texel samples.

Contract
- Texel (row r, column c) of a W x H map has its centre at
  u = (c + 0.5) / W, v = 1 - (r + 0.5) / H: row 0 is the top of the image
  (v = 1), as PNG stores it.
- ``samples`` = n * n stratified samples per texel (n = 1, 2, 3, 4): sample
  (a, b) of texel (r, c) sits at the centre of its stratum,
  column coordinate c + (a + 0.5) / n, row coordinate r + (b + 0.5) / n.
  That is the same as rasterising at n times the resolution with centre
  sampling, which is how it is done here.
- Out: a :class:`TexelSamples` record per covered sample: the flat texel
  index r * W + c, the low face it lies in and its barycentrics
  (b0, b1, b2) with ``point = b0 * P[f0] + b1 * P[f1] + b2 * P[f2]``, and
  its stratum b * n + a within the texel.
- A sample on the shared edge of two triangles belongs to exactly one (a
  half-open span rule); where UV triangles overlap, the later face wins and
  the count of such samples is reported. Triangles with zero UV area produce
  no samples and are counted.
- ``band_rows`` splits the map into bands of texel rows and ``band`` rasterises
  one, so a 4096^2 bake with 16 samples never holds all samples at once.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .modes import VALID_SAMPLES


@dataclass
class TexelSamples:
    """One record per sample: where it is in the map and on the low mesh."""

    texel: np.ndarray  # (N,) int64 flat texel index r * W + c
    face: np.ndarray  # (N,) int64 low face index
    bary: np.ndarray  # (N, 3) float32 barycentrics on that face (a view of a (3, N) array)
    stats: dict = field(default_factory=dict)
    stratum: np.ndarray | None = None  # (N,) the sample's index within its texel, b * n + a

    def __len__(self) -> int:
        return len(self.texel)


def samples_per_side(samples: int) -> int:
    n = int(round(np.sqrt(samples)))
    if samples not in VALID_SAMPLES:
        raise ValueError(f"samples must be one of {VALID_SAMPLES}, got {samples}")
    return n


class UVRasteriser:
    """UV triangles prepared once in super-sampled pixel space; rasterised per band."""

    def __init__(self, uv: np.ndarray, faces: np.ndarray, width: int, height: int, samples: int = 1):
        self.width, self.height = int(width), int(height)
        self.n = samples_per_side(samples)
        n = self.n
        uv = np.asarray(uv, dtype=np.float64)
        faces = np.asarray(faces, dtype=np.int64)
        # Super-sampled coordinates: sample (i, j) has its centre at (i + 0.5, j + 0.5).
        x = uv[faces, 0] * (self.width * n)
        y = (1.0 - uv[faces, 1]) * (self.height * n)
        e1x, e1y = x[:, 1] - x[:, 0], y[:, 1] - y[:, 0]
        e2x, e2y = x[:, 2] - x[:, 0], y[:, 2] - y[:, 0]
        det = e1x * e2y - e2x * e1y
        scale = np.maximum(np.abs(e1x) + np.abs(e1y), np.abs(e2x) + np.abs(e2y)) ** 2
        ok = np.abs(det) > 1e-12 * np.maximum(scale, 1e-300)
        self.degenerate_faces = int((~ok).sum())
        self.faces_used = np.flatnonzero(ok)
        x, y, det = x[ok], y[ok], det[ok]
        e1x, e1y, e2x, e2y = e1x[ok], e1y[ok], e2x[ok], e2y[ok]
        self.x, self.y = x, y
        inv = 1.0 / det
        # Affine map (x - x0, y - y0) -> (b1, b2).
        self.a = np.stack([e2y * inv, -e2x * inv, -e1y * inv, e1x * inv], axis=1)
        # Sample rows j whose centre lies in [ymin, ymax).
        self.j_lo = np.ceil(y.min(axis=1) - 0.5).astype(np.int64)
        self.j_hi = np.ceil(y.max(axis=1) - 0.5).astype(np.int64)
        self.sample_cols = self.width * n

    def band(self, row0: int, row1: int) -> TexelSamples:
        """Samples of texel rows [row0, row1)."""
        n = self.n
        j0, j1 = row0 * n, row1 * n
        lo = np.maximum(self.j_lo, j0)
        hi = np.minimum(self.j_hi, j1)
        tri = np.flatnonzero(hi > lo)
        counts = hi[tri] - lo[tri]
        pair_tri = np.repeat(tri, counts)
        pair_j = _ranges(lo[tri], counts)
        i_start, i_end = self._spans(pair_tri, pair_j + 0.5)
        widths = np.maximum(i_end - i_start, 0)
        # Barycentrics are affine along a row: start value per span plus k * d/dx.
        a = self.a[pair_tri]
        dx = i_start + 0.5 - self.x[pair_tri, 0]
        dy = pair_j + 0.5 - self.y[pair_tri, 0]
        k = _ranges(np.zeros_like(widths), widths)
        # Stored corner-major (3, N), float32: each barycentric is one contiguous row.
        bary = np.empty((3, len(k)), dtype=np.float32)
        for col, (ax, ay) in ((1, (0, 1)), (2, (2, 3))):
            start = a[:, ax] * dx + a[:, ay] * dy
            bary[col] = k * np.repeat(a[:, ax], widths) + np.repeat(start, widths)
        np.subtract(1.0, bary[1], out=bary[0])
        bary[0] -= bary[2]
        s_tri = np.repeat(pair_tri, widths)
        s_j = np.repeat(pair_j, widths)
        s_i = np.repeat(i_start, widths) + k
        keep, multi = self._owners(s_i, s_j, j0, j1)
        texel = (s_j // n) * self.width + (s_i // n)
        stratum = (s_j % n) * n + (s_i % n)
        face = self.faces_used[s_tri]
        stats = _overlap_stats(multi, keep, texel, face)
        if keep is not None:
            texel, face, bary, stratum = texel[keep], face[keep], bary[:, keep], stratum[keep]
        return TexelSamples(texel=texel, face=face, bary=bary.T, stats=stats, stratum=stratum)

    def _spans(self, tri, yc):
        """Half-open column span [i_start, i_end) of each (triangle, sample row) pair."""
        x, y = self.x[tri], self.y[tri]
        xs = []
        for a, b in ((0, 1), (1, 2), (2, 0)):
            ya, yb, xa, xb = y[:, a], y[:, b], x[:, a], x[:, b]
            # Each edge from its lower end (then its left one): the two triangles sharing an edge walk it in
            # opposite directions, and must find the same crossing to the last bit, or a sample exactly on the
            # edge belongs to neither (a hole of a texel on a diagonal seen at 32^2).
            flip = (ya > yb) | ((ya == yb) & (xa > xb))
            ya, yb = np.where(flip, yb, ya), np.where(flip, ya, yb)
            xa, xb = np.where(flip, xb, xa), np.where(flip, xa, xb)
            crosses = (yc >= ya) & (yc < yb)
            t = (yc - ya) / np.where(crosses, yb - ya, 1.0)
            xs.append(np.where(crosses, xa + t * (xb - xa), np.nan))
        xs = np.stack(xs, axis=1)
        with np.errstate(invalid="ignore"):
            xmin, xmax = np.nanmin(xs, axis=1), np.nanmax(xs, axis=1)
        valid = np.isfinite(xmin) & np.isfinite(xmax)
        xmin, xmax = np.where(valid, xmin, 0), np.where(valid, xmax, 0)
        i_start = np.clip(np.ceil(xmin - 0.5), 0, self.sample_cols).astype(np.int64)
        i_end = np.clip(np.ceil(xmax - 0.5), 0, self.sample_cols).astype(np.int64)
        return i_start, np.where(valid, i_end, i_start)

    def _owners(self, s_i, s_j, j0, j1):
        """Where UV triangles overlap, the last writer wins (an O(N) scatter, no sort):
        (the samples kept, or None for all; the samples whose position more than one face covers, or None)."""
        if len(s_i) == 0:
            return None, None
        sid = (s_j - j0) * self.sample_cols + s_i
        owner = np.full((j1 - j0) * self.sample_cols, -1, dtype=np.int64)
        order = np.arange(len(sid))
        owner[sid] = order
        keep = owner[sid] == order
        if keep.all():
            return None, None
        multi = np.bincount(sid, minlength=len(owner))[sid] > 1
        return keep, multi

    def estimated_samples(self) -> int:
        """Sample count from the UV area (exact up to edge effects and overlaps)."""
        e = self.a  # inverse affine maps: |det| of the inverse = 1 / (2 * area)
        area = 0.5 / np.abs(e[:, 0] * e[:, 3] - e[:, 1] * e[:, 2])
        return int(area.sum())

    def band_rows(self, max_samples: int = 1 << 17) -> list:
        """(row0, row1) texel-row ranges covering the map, each of at most ~max_samples samples."""
        rows = max(1, max_samples // max(1, self.sample_cols * self.n))
        return [(row0, min(self.height, row0 + rows)) for row0 in range(0, self.height, rows)]


def _overlap_stats(multi, keep, texel, face, first: int = 8) -> dict:
    """Overlapping UVs in a band: sample positions covered by more than one face (each counted once),
    the texels holding them and the first few faces involved."""
    if multi is None:
        return {"overlapping_samples": 0, "overlapping_texels": 0, "overlapping_faces": []}
    return {"overlapping_samples": int(np.count_nonzero(multi & keep)),
            "overlapping_texels": int(len(np.unique(texel[multi]))),
            "overlapping_faces": np.unique(face[multi])[:first].tolist()}


def _ranges(starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Concatenate arange(s, s + c) for each (s, c), vectorised."""
    total = int(counts.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int64)
    offsets = np.repeat(np.cumsum(counts) - counts, counts)
    return np.repeat(starts, counts) + (np.arange(total) - offsets)


def rasterise(uv, faces, width, height, samples=1) -> TexelSamples:
    """All samples of the map at once (small maps and tests)."""
    r = UVRasteriser(uv, faces, width, height, samples)
    rec = r.band(0, r.height)
    rec.stats["degenerate_faces"] = r.degenerate_faces
    return rec
