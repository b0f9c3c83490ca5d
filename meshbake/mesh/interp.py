"""Barycentric interpolation of vertex attributes at many samples, laid out for speed.

Contract
- ``CornerTable(faces, name=array, ...)`` stores each (V, C) vertex attribute
  per face corner as one float32 table of shape (3 corners, channels, F).
- ``table.at(face, bary)`` with face (N,) and bary (N, 3) (any strides)
  returns {name: (C, N) array}: value = b0 * A[f0] + b1 * A[f1] + b2 * A[f2].
  Results are channel-major ("structure of arrays"): each channel is one
  contiguous row, which is what the per-sample vector maths wants.
- ``TextureSampler(texture, wrap, channels=None)``: an (H, W, C) image (only
  ``channels`` of it, if given) made ready for many lookups: float32, or
  float64 if given so, with a one-texel border laid out by each axis's wrap
  ("repeat", "clamp" or "mirror"); a channel that holds one value (an RGB
  image's alpha) keeps only the value. ``.sample(uv, channels=None)`` gives
  (C, N) C-ordered bilinear samples at (2, N) UVs, texel centres at
  ((c + 0.5) / W, 1 - (r + 0.5) / H) as in the bake. A float32 image's
  varying channels are interleaved (1 or 4 planes) and looked up by OpenCV's
  ``remap`` (all channels in one pass, exact float weights from OpenCV 5:
  about 6 ns a sample for one plane, 15 for four, against 18 a channel for
  numpy's gathers); a float64 one keeps a plane per channel, four gathers
  each (a lookup then costs per channel, so the maps ask only for the
  channels they read). UVs are
  first brought into [0, 1] by the wrap (repeat: the fraction; mirror: the
  fraction of u / 2 folded; clamp: clipped), so the border is all a lookup
  ever reads outside the image. ``TextureSampler.of_codes(layers, wrap)``:
  the same from an image's integer codes and the table of each code's value
  (its channels' planes filled straight from the codes; channels that read
  one plane share it). ``.coordinates(uv)`` is the part of a
  lookup that depends only on ``.layout`` (size, wrap, dtype), so textures
  of one layout read at the same UVs share it (``sample(..., coordinates=)``).
  ``bilinear(texture, uv, wrap, channels)``: the same, for one-off lookups.
- ``lookups_in_calling_thread()``: a context in which OpenCV's lookups use
  no threads of their own (a bake's bands already split the work).
- ``rows(array, index)``: ``array[index]`` along axis 0 for indices known to
  be valid (the gathers of the per-sample stages; much faster than fancy
  indexing of rows).
"""

from __future__ import annotations

import contextlib
import threading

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


def _bordered(values, wrap):
    """An (H, W) image with a one-texel border on each side, laid out by each axis's wrap."""
    h, w = values.shape
    t = np.empty((h + 2, w + 2), dtype=values.dtype)
    t[1:-1, 1:-1] = values
    t[[0, -1], 1:-1] = values[_BORDER[wrap[1]](h)]
    t[:, [0, -1]] = t[:, [i + 1 for i in _BORDER[wrap[0]](w)]]
    return t


def _looked_up(table, codes, out, step=1 << 16):
    """out = table[codes], a block at a time: take turns its indices into intp first, and blocks keep that copy
    in the cache (2x faster on a 2048^2 image)."""
    index = np.empty(min(step, len(codes)), dtype=np.intp)
    for a in range(0, len(codes), step):
        n = min(step, len(codes) - a)
        index[:n] = codes[a:a + n]
        if out.flags.c_contiguous:
            table.take(index[:n], mode="clip", out=out[a:a + n])
        else:  # a channel of an interleaved image
            out[a:a + n] = table.take(index[:n], mode="clip")


class TextureSampler:
    """Bilinear lookups in one (H, W, C) image with its wrap modes; see the module contract."""

    def __init__(self, texture, wrap=("repeat", "repeat"), channels=None):
        texture = np.asarray(texture)
        texture = texture[..., None] if texture.ndim == 2 else texture
        channels = range(texture.shape[2]) if channels is None else channels  # a lookup's cost is per channel
        self._build([(texture[..., c], None) for c in channels], wrap,
                    np.float64 if texture.dtype == np.float64 else np.float32, texture.shape[:2])

    @classmethod
    def of_codes(cls, layers, wrap=("repeat", "repeat")):
        """A float32 sampler of integer codes without a float copy of the image: channel k is ``layers[k]``, an
        (H, W) array of codes with the (levels,) table of each code's value (the same object for channels
        that read one plane: it is built once), or a number (a constant channel: an RGB image's alpha)."""
        sampler = cls.__new__(cls)
        shape = next((layer[0].shape for layer in layers if isinstance(layer, tuple)), (1, 1))
        sampler._build(layers, wrap, np.float32, shape)
        return sampler

    def _build(self, layers, wrap, dtype, shape):
        """Channel planes ("structure of arrays") with a one-texel border laid out by the wraps; a channel that
        holds one value keeps only that value, and a lookup fills it."""
        self.height, self.width = shape
        self.channels, self.wrap, self.dtype = len(layers), tuple(wrap), np.dtype(dtype)
        self.constant, self._plane, planes, index = {}, {}, [], {}
        for c, layer in enumerate(layers):
            if not isinstance(layer, tuple):
                self.constant[c] = self.dtype.type(layer)
                continue
            values, table = layer
            if values.size and values.min() == values.max():
                first = values.flat[0]
                self.constant[c] = self.dtype.type(first if table is None else table[first])
                continue
            if id(layer) not in index:
                index[id(layer)] = len(planes)
                planes.append(layer)
            self._plane[c] = index[id(layer)]
        h, w = self.height, self.width
        # float32 with at most 4 planes: interleaved for OpenCV's remap (all channels in one pass), else planes
        self.interleaved = self.dtype == np.float32 and 0 < len(planes) <= 4 and max(h, w) + 2 < _REMAP_MAX
        if self.interleaved:  # one copy (4096^2 RGBA: 256 MB)
            # 1 or 4 planes: OpenCV 5.1's remap rounds a 2-plane image's weights (errors of 0.03 measured), and
            # 4 run faster than 3 (15 against 19 ns a sample)
            self.image = np.zeros(((h + 2) * (w + 2), 1 if len(planes) == 1 else 4), dtype=self.dtype)
            rows = [self.image[:, k] for k in range(len(planes))]
        else:
            self.planes = np.empty((len(planes), (h + 2) * (w + 2)), dtype=self.dtype)
            rows = list(self.planes)
        for row, (values, table) in zip(rows, planes):
            bordered = _bordered(values, self.wrap).reshape(-1)
            if table is None:
                row[:] = bordered
            else:
                _looked_up(np.asarray(table, dtype=self.dtype), bordered, row)
        if self.interleaved:
            self.image = self.image.reshape(h + 2, w + 2, self.image.shape[1])

    @property
    def layout(self) -> tuple:
        """What the lookup coordinates depend on: textures of one layout share :meth:`coordinates`."""
        return self.height, self.width, self.wrap, self.dtype

    def coordinates(self, uv) -> tuple:
        """Interleaved: (x, y) in the bordered image's texels (centres at integers), float32. Planes: (flat
        index of each sample's top-left corner in the bordered image, x and y fractions), in the image's
        precision (float32 UVs stay float32: they come from a float32 corner table)."""
        h, w, dtype = self.height, self.width, self.dtype
        u, v = np.asarray(uv[0], dtype=dtype), np.asarray(uv[1], dtype=dtype)
        if self.interleaved:
            x = np.multiply(_folded(u, self.wrap[0]), w, dtype=np.float32)  # folded: 0.5 .. w + 0.5, in the border
            x += 0.5
            y = np.subtract(1.0, _folded(v, self.wrap[1]), dtype=np.float32)
            y *= h
            y += 0.5
            if not np.isfinite(x.sum() + y.sum()):  # NaN UVs read a border texel
                x[~np.isfinite(x)] = 0.0
                y[~np.isfinite(y)] = 0.0
            return x, y
        x = _folded(u, self.wrap[0]) * dtype.type(w)  # +1 for the border, -0.5 to texel centres
        x += dtype.type(0.5)
        y = dtype.type(1.0) - _folded(v, self.wrap[1])
        y *= dtype.type(h)
        y += dtype.type(0.5)
        x0, y0 = np.floor(x), np.floor(y)
        a, column = y0.astype(np.intp), x0.astype(np.intp)  # intp: take converts any other index type first
        if not np.isfinite(x.sum() + y.sum()):  # folded UVs index 0 .. w, h (1 lands on the far border); NaN
            np.clip(a, 0, h, out=a)  # UVs would index anywhere: they read a border texel
            np.clip(column, 0, w, out=column)
        a *= w + 2
        a += column
        x -= x0
        y -= y0
        return a, x, y

    def sample(self, uv, channels=None, coordinates=None) -> np.ndarray:
        """(C, N) C-ordered bilinear samples (``channels``: rows of the sampler's own channels)."""
        coordinates = self.coordinates(uv) if coordinates is None else coordinates
        channels = range(self.channels) if channels is None else channels
        if self.interleaved:
            return self._remapped(coordinates, channels)
        a, fx, fy = coordinates
        out = np.empty((len(channels), len(a)), dtype=self.dtype)
        row = self.width + 2
        corners = a, a + 1, a + row, a + row + 1
        right, bottom = np.empty_like(out[0]), np.empty_like(out[0])  # scratch rows, reused by every channel
        done = {}  # plane -> the row that holds its samples (a gray image's R, G and B read one plane)
        for k, c in enumerate(channels):
            if c in self.constant:
                out[k] = self.constant[c]
                continue
            if self._plane[c] in done:
                out[k] = out[done[self._plane[c]]]
                continue
            done[self._plane[c]] = k
            plane, top = self.planes[self._plane[c]], out[k]
            _lerp(plane, corners[0], corners[1], fx, top, right)
            _lerp(plane, corners[2], corners[3], fx, bottom, right)
            bottom -= top
            bottom *= fy
            top += bottom
        return out

    def _remapped(self, coordinates, channels) -> np.ndarray:
        """OpenCV's bilinear remap of the interleaved image, every plane in one pass, split straight into the
        output rows. A remap's map is at most 32,766 x 32,766: the samples go as rows of _REMAP_COLUMNS, and
        the rest as one short row."""
        cv2 = _opencv()
        x, y = coordinates
        n, planes = len(x), self.image.shape[2]
        out = np.empty((len(channels), n), dtype=np.float32)
        first = {}  # plane -> the output row that receives it
        for k, c in enumerate(channels):
            if c not in self.constant:
                first.setdefault(self._plane[c], k)
        if first:
            step = (_REMAP_MAX - 1) * _REMAP_COLUMNS
            for a in range(0, n, step):
                full = a + (min(step, n - a) // _REMAP_COLUMNS) * _REMAP_COLUMNS
                for lo, hi, shape in ((a, full, (-1, _REMAP_COLUMNS)), (full, min(a + step, n), (1, -1))):
                    if hi > lo:
                        self._remap_rows(cv2, x[lo:hi].reshape(shape), y[lo:hi].reshape(shape),
                                         [out[first[p], lo:hi].reshape(shape) if p in first else None
                                          for p in range(planes)])
        for k, c in enumerate(channels):
            if c in self.constant:
                out[k] = self.constant[c]
            elif first[self._plane[c]] != k:  # a second channel reading one plane (a gray image's G, B)
                out[k] = out[first[self._plane[c]]]
        return out

    def _remap_rows(self, cv2, mx, my, rows) -> None:
        """Remap into ``rows`` (one (r, c) view per plane, None for a plane nobody reads)."""
        if len(rows) == 1:
            cv2.remap(self.image, mx, my, cv2.INTER_LINEAR, dst=rows[0], borderMode=cv2.BORDER_REPLICATE)
            return
        looked = cv2.remap(self.image, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        cv2.split(looked, [np.empty(mx.shape, np.float32) if r is None else r for r in rows])


@contextlib.contextmanager
def lookups_in_calling_thread():
    """Inside ``with`` (nestable, from any thread), OpenCV runs each lookup in the thread that asks for it:
    its own pool otherwise runs on top of a bake's band threads (and of ``--threads``), which cost 20-40 %
    more CPU, measured. The setting is changed at the first lookup inside (a bake without textures does
    not even import OpenCV) and restored when the last ``with`` ends."""
    with _POOL_LOCK:
        _POOL["depth"] += 1
    try:
        yield
    finally:
        with _POOL_LOCK:
            _POOL["depth"] -= 1
            if not _POOL["depth"] and _POOL["before"] is not None:
                import cv2

                cv2.setNumThreads(_POOL["before"])
                _POOL["before"] = None


def _opencv():
    """cv2, its own pool turned off if a lookup runs inside :func:`lookups_in_calling_thread`."""
    import cv2

    with _POOL_LOCK:
        if _POOL["depth"] and _POOL["before"] is None:
            _POOL["before"] = cv2.getNumThreads()
            cv2.setNumThreads(1)
    return cv2


_POOL_LOCK = threading.Lock()
_POOL = {"depth": 0, "before": None}  # open contexts; OpenCV's thread count before the first lookup in them
_REMAP_MAX = 32767  # OpenCV's remap: image sides and map rows below this
_REMAP_COLUMNS = 1024  # samples per row of a remap map


def _lerp(plane, left, right_index, fx, out, scratch):
    """out = plane[left] + (plane[right_index] - plane[left]) * fx, in place."""
    plane.take(left, mode="clip", out=out)
    plane.take(right_index, mode="clip", out=scratch)
    scratch -= out
    scratch *= fx
    out += scratch


def bilinear(texture, uv, wrap=("repeat", "repeat"), channels=None) -> np.ndarray:
    """(C, N) bilinear samples of an (H, W, C) texture (row 0 = v 1) at (2, N) UVs (only ``channels``: (len, N))."""
    return TextureSampler(texture, wrap).sample(uv, channels)
