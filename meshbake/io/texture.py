"""Texture images: their stored codes, their linear values and their samplers; the sRGB curves.

Contract
- ``Texture(label, read)``: ``read()`` -> encoded image bytes (PNG, JPEG...);
  ``label`` names it in errors (the path, or "GLB image 0"). Read once, on
  first use, through :func:`meshbake.io.png_read.read_png_bytes` (which
  checks the decoded size); a texture that cannot be read is an
  ``InputError`` naming the material and the texture. Thread-safe: it may be
  read (and its samplers made) ahead on threads, and one that asks while
  that runs waits for it.
- ``Texture.codes(material)`` -> ((H, W, C) stored samples, the reader's
  info): integer codes 0 .. 2^bits - 1 (C = 1 gray, 2 gray + alpha, 3 RGB,
  4 RGBA), or floats in [0, 1] for a float image; row 0 = the top (v = 1).
- ``Texture.values(material, what)`` -> the stored samples as float64 in
  [0, 1]: (H, W) for gray (its alpha dropped), else (H, W, C) (data, not
  colour: the normal texture).
- ``Texture.decoded(material, srgb)`` -> (H, W, 4) float32 RGBA: colour
  sRGB-decoded to linear (``srgb``) or as stored (data), alpha linear, 1
  where the image has none; gray fills R, G and B.
- ``Texture.sampler(material, srgb, wrap, channels)``: a
  :class:`meshbake.mesh.interp.TextureSampler` of those RGBA ``channels``
  (None: all four), made from the codes through a table of each code's
  value (no float copy of the image; a gray image's R, G and B share one
  plane), the same values as ``decoded``; one per (encoding, wrap,
  channels): the slots that read the same ones share it.
- ``srgb_to_linear`` / ``linear_to_srgb``: the sRGB curves on floats;
  ``srgb_codes(c)``: the uint8 8-bit sRGB codes of linear values, as the
  curve rounded but without its powers; ``srgb_8bit(c)``: the same as k / 255.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

import numpy as np

from meshbake.core.errors import InputError


def srgb_to_linear(c):
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _code_values(bit_depth: int, srgb: bool) -> np.ndarray:
    """float32 value of each of the 2^bits codes an image stores: code / max, sRGB-decoded for colour (a table:
    the curve's powers cost ~1 s on a 2048^2 texture, and it is exact for the codes the file can hold)."""
    value = np.arange(1 << bit_depth) / ((1 << bit_depth) - 1)
    return (srgb_to_linear(value) if srgb else value).astype(np.float32)


def _srgb_decoded(values: np.ndarray, bit_depth: int) -> np.ndarray:
    """sRGB -> linear of an image's [0, 1] values, through :func:`_code_values`."""
    levels = (1 << bit_depth) - 1
    return _code_values(bit_depth, True)[np.rint(values * levels).astype(np.uint16 if bit_depth > 8 else np.uint8)]


def linear_to_srgb(c):
    c = np.clip(np.asarray(c, dtype=np.float64), 0.0, 1.0)
    return np.where(c <= 0.0031308, c * 12.92, 1.055 * c ** (1 / 2.4) - 0.055)


_BUCKETS = 1 << 16  # linear [0, 1] in buckets: at most 0.05 of an 8-bit sRGB step each (slope <= 12.92)
_BLOCK = 1 << 16  # values per step: the bucket indices stay in the cache
_SRGB8 = {}  # {dtype: (code at each bucket's start, the one code threshold inside the bucket or inf)}


def _srgb8_tables(dtype) -> tuple:
    if dtype not in _SRGB8:
        thresholds = srgb_to_linear((np.arange(255) + 0.5) / 255)  # the linear values of the half-codes
        start = np.arange(_BUCKETS + 1) / _BUCKETS
        base = np.searchsorted(thresholds, start[:-1], side="right")
        inside = thresholds[np.minimum(base, 254)]
        inside = np.where((base < 255) & (inside < start[1:]), inside, np.inf)
        if dtype == np.float32:  # the least float32 >= each threshold: a float32 value compares as exactly
            low = inside.astype(np.float32)
            inside = np.where(low < inside, np.nextafter(low, np.float32(np.inf)), low)
        _SRGB8[dtype] = (base.astype(np.uint8), inside)
    return _SRGB8[dtype]


def srgb_codes(c) -> np.ndarray:
    """uint8 ``rint(linear_to_srgb(c) * 255)``, the 8-bit sRGB code of each linear value, without a power per
    value: a code is the number of code thresholds (the linear values of the half-codes) at or below the
    value; the value's bucket gives the count at its start and the one threshold it may hold (an exact
    compare, in the value's precision). 5x faster than the curve; the same codes (tested)."""
    c = np.asarray(c)
    dtype = np.dtype(np.float32 if c.dtype == np.float32 else np.float64)
    base, inside = _srgb8_tables(dtype)
    flat = c.reshape(-1).astype(dtype, copy=False)
    out = np.empty(flat.shape, dtype=np.uint8)
    for a in range(0, len(flat), _BLOCK):
        v = np.clip(flat[a:a + _BLOCK], 0.0, 1.0)
        bucket = v * dtype.type(_BUCKETS)
        np.minimum(bucket, _BUCKETS - 1, out=bucket)
        bucket = bucket.astype(np.intp)
        code = base.take(bucket, mode="clip")
        code += v >= inside.take(bucket, mode="clip")
        out[a:a + _BLOCK] = code
    return out.reshape(c.shape)


_CODE_VALUE = np.arange(256, dtype=np.float32) / np.float32(255)


def srgb_8bit(c) -> np.ndarray:
    """``rint(linear_to_srgb(c) * 255) / 255``: :func:`srgb_codes` as float32 k / 255 (a PNG writer's input)."""
    return _CODE_VALUE.take(srgb_codes(c))


@dataclass
class Texture:
    label: str
    read: object  # () -> bytes
    _cache: dict = field(default_factory=dict, repr=False)  # {"codes", srgb: decoded, (srgb, wrap, channels): sampler}
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False, compare=False)

    def __getstate__(self):  # a copied mesh copies its textures: a lock is not copied, but made anew
        return {**self.__dict__, "_lock": None}

    def __setstate__(self, state):
        self.__dict__.update(state, _lock=threading.Lock())

    def codes(self, material: str, what: str = "texture") -> tuple:
        """((H, W, C) stored samples, info), read once (see the contract); ``what`` names it in an error."""
        with self._lock:
            if "codes" not in self._cache:
                self._cache["codes"] = _read_codes(self, material, what)
            return self._cache["codes"]

    def values(self, material: str, what: str = "texture") -> np.ndarray:
        img, info = self.codes(material, what)
        values = img / float((1 << info["bit_depth"]) - 1) if img.dtype.kind in "ui" else np.asarray(img, np.float64)
        return values[..., 0] if values.shape[2] <= 2 else values

    def decoded(self, material: str, srgb: bool = True) -> np.ndarray:
        img, info = self.codes(material)
        with self._lock:
            return self._decoded(img, info, srgb)

    def _decoded(self, img, info, srgb: bool) -> np.ndarray:
        """The (H, W, 4) decode of the codes, made once; the caller holds the lock."""
        if srgb not in self._cache:
            self._cache[srgb] = _decode(img, info["bit_depth"], srgb)
        return self._cache[srgb]

    def sampler(self, material: str, srgb: bool, wrap: tuple, channels=None):
        """The image ready for bilinear lookups with ``wrap`` of RGBA ``channels`` (None: all four)."""
        from meshbake.mesh.interp import TextureSampler

        key = (srgb, tuple(wrap), None if channels is None else tuple(channels))
        img, info = self.codes(material)
        with self._lock:
            if key not in self._cache:
                channels = range(4) if channels is None else channels
                if img.dtype.kind in "ui":  # from the codes, through their values' tables
                    self._cache[key] = TextureSampler.of_codes(_layers(img, info["bit_depth"], srgb, channels), wrap)
                else:  # a float image: from its decode, made once for ``decoded`` too
                    self._cache[key] = TextureSampler(self._decoded(img, info, srgb), wrap, channels)
            return self._cache[key]


def _read_codes(tex: Texture, material: str, what: str) -> tuple:
    from .png_read import read_png_bytes

    try:
        data = tex.read()
        img, info = read_png_bytes(data, tex.label, levels=True, gray_alpha=True)
    except InputError as exc:
        raise InputError(f"material {material!r}: {what} {exc}") from None
    except (OSError, ValueError) as exc:  # ValueError: a malformed data: URI
        raise InputError(f"material {material!r}: {what} {tex.label}: cannot read ({exc})") from None
    img = np.asarray(img)
    return (img[..., None] if img.ndim == 2 else img), info


def _sources(stored: int) -> tuple:
    """The stored channel each of R, G, B, A reads (None: A of an image without alpha, 1)."""
    return {1: (0, 0, 0, None), 2: (0, 0, 0, 1), 3: (0, 1, 2, None)}.get(stored, (0, 1, 2, 3))


def _layers(codes, bit_depth: int, srgb: bool, channels) -> list:
    """The sampler's channels from integer codes: (stored codes, table of each code's value) or 1.0; the RGBA
    channels reading one stored channel get one layer (a gray image's R, G and B)."""
    source, made = _sources(codes.shape[2]), {}
    for c in channels:
        s = source[c]
        if s is not None and s not in made:
            made[s] = (codes[..., s], _code_values(bit_depth, srgb and c < 3))
    return [1.0 if source[c] is None else made[source[c]] for c in channels]


def _decode(img: np.ndarray, bit_depth: int, srgb: bool = True) -> np.ndarray:
    """(H, W, 4) float32 RGBA of stored samples (see the contract)."""
    source = _sources(img.shape[2])
    rgba = np.ones(img.shape[:2] + (4,), dtype=np.float32)
    if img.dtype.kind in "ui":  # codes 0 .. 2^bits - 1: the value (or its sRGB decoding) of each code
        for c, s in enumerate(source):
            if s is not None:
                rgba[..., c] = _code_values(bit_depth, srgb and c < 3).take(img[..., s], mode="clip")
        return rgba
    img = np.asarray(img, dtype=np.float64)  # a float image (Pillow's mode F)
    for c, s in enumerate(source):
        if s is not None:
            rgba[..., c] = _srgb_decoded(img[..., s], bit_depth) if srgb and c < 3 else img[..., s]
    return rgba
