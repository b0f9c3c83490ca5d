"""Barycentric interpolation of vertex attributes at many samples, laid out for speed.

Contract
- ``CornerTable(faces, name=array, ...)`` stores each (V, C) vertex attribute
  per face corner as one float32 table of shape (3 corners, channels, F).
- ``table.at(face, bary)`` with face (N,) and bary (N, 3) (any strides)
  returns {name: (C, N) array}: value = b0 * A[f0] + b1 * A[f1] + b2 * A[f2].
  Results are channel-major ("structure of arrays"): each channel is one
  contiguous row, which is what the per-sample vector maths wants.
- ``bilinear(texture, uv, wrap)``: (C, N) bilinear samples of an (H, W, C)
  image at (2, N) UVs, texel centres at ((c + 0.5) / W, 1 - (r + 0.5) / H)
  as in the bake, each axis wrapped "repeat", "clamp" or "mirror".
"""

from __future__ import annotations

import numpy as np


class CornerTable:
    def __init__(self, faces: np.ndarray, **attributes):
        faces = np.asarray(faces)
        columns, self.slices, start = [], {}, 0
        for name, values in attributes.items():
            if values is None:
                continue
            values = np.asarray(values)
            values = values[:, None] if values.ndim == 1 else values
            columns += [values[:, c] for c in range(values.shape[1])]
            self.slices[name] = slice(start, start + values.shape[1])
            start += values.shape[1]
        # Filled in place, one (corner, channel) row at a time: no full-size temporaries
        # (a 20M-triangle high's normal table is 0.7 GB).
        self.table = np.empty((3, len(columns), len(faces)), dtype=np.float32)
        for k in range(3):
            corner = np.ascontiguousarray(faces[:, k])
            for c, column in enumerate(columns):
                self.table[k, c] = column[corner]

    def at(self, face: np.ndarray, bary: np.ndarray) -> dict:
        g = self.table.take(face, axis=2)  # (3, C, N)
        b = np.asarray(bary, dtype=np.float32)
        out = g[0] * b[:, 0]
        out += g[1] * b[:, 1]
        out += g[2] * b[:, 2]
        return {name: out[sl] for name, sl in self.slices.items()}


def dot(a, b):
    """Row-wise dot of two (3, N) channel-major vector arrays."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a, b):
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def normalised(v, fallback=(0.0, 0.0, 1.0), axis=0):
    """Unit vectors along ``axis`` (0: channel-major (3, N); -1: (..., 3)); zero ones become ``fallback``."""
    v = np.moveaxis(np.asarray(v), axis, 0)
    length = np.sqrt(dot(v, v))
    bad = ~(length > 1e-30)
    out = v / np.where(bad, 1.0, length)
    if bad.any():
        out[:, bad] = np.asarray(fallback, dtype=out.dtype)[:, None]
    return np.moveaxis(out, 0, axis)


def scatter_sum(index: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """Sum the rows of (N, C) ``values`` into (n, C) by ``index`` (a bincount per channel)."""
    return np.stack([np.bincount(index, weights=values[:, k], minlength=n) for k in range(values.shape[1])],
                    axis=1)


def _wrapped(i, n, mode):
    if mode == "clamp":
        return np.clip(i, 0, n - 1)
    if mode == "mirror":
        j = np.mod(i, 2 * n)
        return np.where(j < n, j, 2 * n - 1 - j)
    return np.mod(i, n)


def bilinear(texture, uv, wrap=("repeat", "repeat"), channels=None) -> np.ndarray:
    """(C, N) bilinear samples of an (H, W, C) texture (row 0 = v 1) at (2, N) UVs (only ``channels``: (len, N)).

    One flat gather per channel and float32 weights: 2-3x faster than gathering (N, C) rows.
    """
    h, w = texture.shape[:2]
    flat = texture.reshape(h * w, -1)
    x = uv[0] * w - 0.5
    y = (1.0 - uv[1]) * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    weight = np.float32 if texture.dtype == np.float32 else np.float64
    fx, fy = (x - x0).astype(weight), (y - y0).astype(weight)
    x0, y0 = x0.astype(np.int64), y0.astype(np.int64)
    xa, xb = _wrapped(x0, w, wrap[0]), _wrapped(x0 + 1, w, wrap[0])
    ya, yb = _wrapped(y0, h, wrap[1]) * w, _wrapped(y0 + 1, h, wrap[1]) * w
    a, b, c, d = ya + xa, ya + xb, yb + xa, yb + xb
    channels = range(flat.shape[1]) if channels is None else channels
    out = np.empty((len(channels), len(x)), dtype=np.float64)
    for row, k in enumerate(channels):
        ch = flat[:, k]
        out[row] = (ch[a] * (1 - fx) + ch[b] * fx) * (1 - fy) + (ch[c] * (1 - fx) + ch[d] * fx) * fy
    return out
