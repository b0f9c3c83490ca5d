"""Barycentric interpolation of vertex attributes at many samples, laid out for speed.

Contract
- ``CornerTable(faces, name=array, ...)`` stores each (V, C) vertex attribute
  per face corner as one float32 table of shape (3 corners, channels, F).
- ``table.at(face, bary)`` with face (N,) and bary (N, 3) (any strides)
  returns {name: (C, N) array}: value = b0 * A[f0] + b1 * A[f1] + b2 * A[f2].
  Results are channel-major ("structure of arrays"): each channel is one
  contiguous row, which is what the per-sample vector maths wants.
- ``TextureSampler(texture, wrap)``: an (H, W, C) image made ready for many
  lookups (float32, or float64 if given so, with a one-texel border laid out
  by each axis's wrap: "repeat", "clamp" or "mirror"); ``.sample(uv,
  channels=None)`` gives (C, N) bilinear samples at (2, N) UVs (a view of an
  (N, C) array: one row gather per corner serves every channel), texel
  centres at ((c + 0.5) / W, 1 - (r + 0.5) / H) as in the bake. UVs are
  first brought into [0, 1] by the wrap (repeat: the fraction; mirror: the
  fraction of u / 2 folded; clamp: clipped), so the border is all a lookup
  ever reads outside the image. ``.coordinates(uv)`` is the part of a
  lookup that depends only on ``.layout`` (size, wrap, dtype), so textures
  of one layout read at the same UVs share it (``sample(..., coordinates=)``).
  ``bilinear(texture, uv, wrap, channels)``: the same, for one-off lookups.
- ``rows(array, index)``: ``array[index]`` along axis 0 for indices known to
  be valid (the gathers of the per-sample stages; much faster than fancy
  indexing of rows).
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
        g = self.table.take(face, axis=2, mode="clip")  # (3, C, N); "clip": no per-index check (3x faster)
        b = np.asarray(bary, dtype=np.float32)
        out = g[0] * b[:, 0]
        out += g[1] * b[:, 1]
        out += g[2] * b[:, 2]
        return {name: out[sl] for name, sl in self.slices.items()}


def rows(array, index):
    """``array[index]`` along axis 0 for valid indices: ``take`` without its per-index check, 3-5x faster than
    fancy indexing for rows of a 2-D array (and the same for 1-D)."""
    return array.take(index, axis=0, mode="clip")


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


# The texels just outside each end of an axis of n texels (index -1 and n) under each wrap mode.
_BORDER = {"repeat": lambda n: [n - 1, 0], "clamp": lambda n: [0, n - 1], "mirror": lambda n: [0, n - 1]}


def _folded(u, mode):
    """UVs of one axis brought into [0, 1] by the wrap mode (the bilinear function is periodic or even there)."""
    if mode == "clamp":
        return np.clip(u, 0.0, 1.0)
    if mode == "mirror":
        j = u - 2.0 * np.floor(u * 0.5)  # [0, 2)
        return np.where(j <= 1.0, j, 2.0 - j)
    return u - np.floor(u)


class TextureSampler:
    """Bilinear lookups in one (H, W, C) image with its wrap modes; see the module contract."""

    def __init__(self, texture, wrap=("repeat", "repeat")):
        texture = np.asarray(texture)
        texture = texture[..., None] if texture.ndim == 2 else texture
        self.height, self.width, self.channels = texture.shape
        self.wrap = tuple(wrap)
        dtype = np.float64 if texture.dtype == np.float64 else np.float32
        h, w = self.height, self.width
        t = np.empty((h + 2, w + 2, self.channels), dtype=dtype)  # one copy: a 4096^2 RGBA is 256 MB
        t[1:-1, 1:-1] = texture
        t[0, 1:-1], t[-1, 1:-1] = texture[_BORDER[self.wrap[1]](h)]
        t[:, 0], t[:, -1] = t[:, [i + 1 for i in _BORDER[self.wrap[0]](w)]].transpose(1, 0, 2)
        self.flat = t.reshape(-1, self.channels)

    @property
    def layout(self) -> tuple:
        """What the lookup coordinates depend on: textures of one layout share :meth:`coordinates`."""
        return self.height, self.width, self.wrap, self.flat.dtype

    def coordinates(self, uv) -> tuple:
        """(flat index of each sample's top-left corner in the bordered image, x and y fractions)."""
        h, w, dtype = self.height, self.width, self.flat.dtype
        x = (_folded(uv[0], self.wrap[0]) * w + 0.5).astype(dtype)  # +1 for the border, -0.5 to texel centres
        y = ((1.0 - _folded(uv[1], self.wrap[1])) * h + 0.5).astype(dtype)
        x0, y0 = np.floor(x), np.floor(y)
        # clip: u folded to exactly 1 sits on the border's far edge; NaN UVs read a border texel
        a = np.clip(y0.astype(np.int64), 0, h) * (w + 2) + np.clip(x0.astype(np.int64), 0, w)
        return a, x - x0, y - y0

    def sample(self, uv, channels=None, coordinates=None) -> np.ndarray:
        a, fx, fy = self.coordinates(uv) if coordinates is None else coordinates
        row, c = self.width + 2, self.channels
        # The lerps on the flat (N * C) rows with the fractions repeated per channel: broadcasting an (N, 1)
        # column over (N, C) rows runs numpy's inner loop C texels at a time (~25% slower here).
        fx, fy = np.repeat(fx, c), np.repeat(fy, c)
        top, right = self.flat.take(a, axis=0).reshape(-1), self.flat.take(a + 1, axis=0).reshape(-1)
        right -= top
        right *= fx
        top += right
        bottom, right = self.flat.take(a + row, axis=0).reshape(-1), self.flat.take(a + row + 1, axis=0).reshape(-1)
        right -= bottom
        right *= fx
        bottom += right
        bottom -= top
        bottom *= fy
        top += bottom
        top = top.reshape(-1, c)
        return (top if channels is None else top[:, list(channels)]).T


def bilinear(texture, uv, wrap=("repeat", "repeat"), channels=None) -> np.ndarray:
    """(C, N) bilinear samples of an (H, W, C) texture (row 0 = v 1) at (2, N) UVs (only ``channels``: (len, N))."""
    return TextureSampler(texture, wrap).sample(uv, channels)
