"""Read and write PNG maps as linear data, at 8 or 16 bits per sample.

Contract
--------
``encode_png(array, bit_depth=8, text=None) -> bytes``
    ``array`` is either floats (clipped to [0, 1] first) or integers written
    as is (``uint8`` for 8-bit, ``uint16`` for 16-bit; any other integer
    dtype is refused rather than guessed at).  Shapes: ``(H, W)`` grayscale,
    ``(H, W, 3)`` RGB, ``(H, W, 4)`` RGBA (``(H, W, 1)`` is taken as gray).
    Floats are quantised as ``round(x * (2**bit_depth - 1))`` (round half to
    even, like Python's ``round``); NaN is refused with ``ValueError``.
    Row 0 of the array is the TOP row of the image (the first row written).
    ``bit_depth`` is 8 or 16; 16-bit samples are big-endian, as PNG requires.
    ``text`` is an optional ``{str: str}`` written as tEXt chunks (an iTXt
    chunk, UTF-8, for a value that is not Latin-1); keys follow the PNG
    keyword rule: 1-79 printable Latin-1 characters, no leading, trailing or
    double spaces (colons are fine, e.g. ``"meshbake:height_min"``).
    The file holds only IHDR, tEXt/iTXt, IDAT and IEND: never gAMA, sRGB,
    iCCP or cHRM, because maps are linear data and must not be colour
    managed; except ``srgb=True`` (the base-colour map, which is colour):
    one sRGB chunk.  Compression: see below.

``write_png(path, array, bit_depth=8, text=None) -> Path``
    ``encode_png`` then ``meshbake.core.atomic.write_bytes`` (temporary file in
    the same folder + atomic rename), so a crash never leaves half a file.

``read_png(path) -> (array, info)``
    ``array`` is float64 in [0, 1]: ``(H, W)`` for grayscale (the alpha of
    grayscale+alpha is dropped), ``(H, W, 3)`` for RGB and ``(H, W, 4)`` for
    RGBA, each sample divided by ``2**bit_depth - 1``.  16-bit PNGs are read
    at full precision by the decoder in this module (Pillow truncates 16-bit
    RGB, RGBA and gray+alpha to 8 bits); interlaced 16-bit colour PNGs are
    refused.  Everything else (8-bit, palette, 1/2/4-bit, interlaced, JPEG,
    TGA, BMP, TIFF, ...) goes through Pillow; palette images come back as RGB,
    or RGBA when the palette has transparency.
    ``info`` = ``{"bit_depth": 8 or 16, "channels": 1-4, "text": {...},
    "width": W, "height": H}``.  For PNG, bit_depth and channels are as
    stored in IHDR (1/2/4-bit are reported as 8; palette as 3, or 4 with
    transparency); text holds the tEXt, zTXt and iTXt chunks.  For other
    formats bit_depth is 8 (16 for Pillow's 16/32-bit integer and float
    modes) and text is empty.
    A missing file raises ``InputError("<path>: no such file")``; a file
    that does not decode raises ``InputError("<path>: not a decodable image
    (<why>)")``.

``to_luminance(array) -> (H, W)``
    Rec. 709 luma weights (0.2126, 0.7152, 0.0722) of RGB or RGBA (alpha
    ignored), on the values as given (maps are linear already); a 2-D array
    is returned as float64 unchanged.

Compression (measured on synthetic normal maps on a 2-core machine)
-------------------------------------------------------------------
Every row uses filter type 2, "Up" (each byte minus the byte above: one
numpy subtraction for the whole image).  On smooth maps Up is ~40% smaller
than no filter and as good as Sub; Average and Paeth are 3-6% smaller still
but cost far more numpy work, and Up rows decode with one add per row.
8-bit: zlib level 5.  A 4096x4096 RGB map encodes in ~1.1 s, within 1-3% of
level 6's size; level 6 alone took 1.2-2.1 s in zlib (its lazy matching is
slow on very smooth data).  16-bit: zlib's Z_RLE strategy.  The low bytes
are nearly noise, so LZ matching finds little: Z_RLE was 3x faster than
level 6 and the same size within 3%.

16-bit decoding undoes None/Sub/Up row by row with numpy.  Files from other
tools usually use Average/Paeth, whose prediction needs the pixel just
decoded on the left; those are undone one anti-diagonal at a time instead
(~3 s for a 4096x4096 16-bit RGB file, against ~1 s for Up only).
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from meshbake.core.atomic import write_bytes

from .png_read import PNG_SIGNATURE, read_png  # noqa: F401  (re-exported)

__all__ = ["encode_png", "write_png", "read_png", "to_luminance"]

ZLIB_LEVEL_8 = 5  # see "Compression" in the module docstring
ZLIB_STRATEGY_16 = zlib.Z_RLE
BAND_SAMPLES = 1 << 18  # samples quantised and filtered per step
IDAT_CHUNK = 1 << 24  # split IDAT so no chunk nears PNG's 2**31 - 1 limit
REC709 = np.array([0.2126, 0.7152, 0.0722])

_COLOR_TYPE = {1: 0, 3: 2, 4: 6}  # channels written -> IHDR colour type
# --------------------------------------------------------------------- encode


def encode_png(array, bit_depth: int = 8, text: dict[str, str] | None = None, srgb: bool = False) -> bytes:
    """Encode a float or integer image array as PNG bytes (see module doc); ``srgb``: the
    samples are sRGB-encoded colour (an sRGB chunk, perceptual intent), not linear data."""
    a = _check_array(array, bit_depth)
    height, width = a.shape[:2]
    channels = 1 if a.ndim == 2 else a.shape[2]
    ihdr = struct.pack(">IIBBBBB", width, height, bit_depth, _COLOR_TYPE[channels], 0, 0, 0)
    parts = [PNG_SIGNATURE, _chunk(b"IHDR", ihdr)] + ([_chunk(b"sRGB", b"\x00")] if srgb else [])
    parts += [_text_chunk(key, value) for key, value in (text or {}).items()]  # checked first: cheap
    view = memoryview(_deflate_rows(a, bit_depth))
    parts += [_chunk(b"IDAT", view[i : i + IDAT_CHUNK]) for i in range(0, len(view), IDAT_CHUNK)]
    parts.append(_chunk(b"IEND", b""))
    return b"".join(parts)


def write_png(path, array, bit_depth: int = 8, text: dict[str, str] | None = None) -> Path:
    """Encode ``array`` and write it to ``path`` atomically; returns the path."""
    return write_bytes(path, encode_png(array, bit_depth, text))


def _check_array(array, bit_depth: int) -> np.ndarray:
    """The array to encode, once its shape, dtype and values are acceptable."""
    if bit_depth not in (8, 16):
        raise ValueError(f"bit_depth must be 8 or 16, not {bit_depth!r}")
    a = np.asarray(array)
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[..., 0]
    if not (a.ndim == 2 or (a.ndim == 3 and a.shape[2] in (3, 4))) or 0 in a.shape:
        raise ValueError(f"expected an (H, W), (H, W, 3) or (H, W, 4) array, got shape {a.shape}")
    if a.dtype.kind == "f" and not np.isfinite(a).all():  # never write NaN or inf as pixels
        raise ValueError("image has NaN or infinite values")
    if max(a.shape[:2]) >= 2**31:
        raise ValueError(f"image too large for PNG: {a.shape}")
    if a.dtype.kind != "f" and (a.dtype.kind != "u" or a.dtype.itemsize != bit_depth // 8):
        # Scaling an arbitrary integer range would be a guess: refuse it.
        raise ValueError(
            f"non-float arrays must be uint8 for bit_depth 8 or uint16 for bit_depth 16, "
            f"got {a.dtype} with bit_depth {bit_depth}"
        )
    return a


def _deflate_rows(a: np.ndarray, bit_depth: int) -> bytes:
    """Quantise, Up-filter and compress in bands of rows.

    Bands of ~2**18 samples keep the float temporaries in cache and avoid an
    8-byte-per-sample copy of the whole image; the zlib stream is the same
    as compressing everything at once.
    """
    level, strategy = (ZLIB_LEVEL_8, zlib.Z_DEFAULT_STRATEGY) if bit_depth == 8 else (1, ZLIB_STRATEGY_16)
    compressor = zlib.compressobj(level, zlib.DEFLATED, 15, 9, strategy)
    band = max(1, BAND_SAMPLES // (a.size // a.shape[0]))
    pieces, prior = [], None
    for y in range(0, a.shape[0], band):
        rows = _sample_rows(quantise(a[y : y + band], bit_depth))
        pieces.append(compressor.compress(_filter_up(rows, prior)))
        prior = rows[-1]
    pieces.append(compressor.flush())
    return b"".join(pieces)


def quantise(a: np.ndarray, bit_depth: int) -> np.ndarray:
    """Floats -> round(clip(x, 0, 1) * (2**bits - 1)) as uint8/uint16; ints pass."""
    if a.dtype.kind != "f":
        return a
    x = np.clip(a, 0.0, 1.0).astype(np.float64, copy=False)  # a fresh array: safe in place
    if np.isnan(x).any():
        raise ValueError("cannot encode NaN values")
    x *= 2**bit_depth - 1
    return np.rint(x, out=x).astype(np.uint8 if bit_depth == 8 else np.uint16)


def _sample_rows(samples: np.ndarray) -> np.ndarray:
    """Samples as an (H, bytes per row) uint8 array, 16-bit ones big-endian."""
    if samples.dtype.itemsize == 2:
        samples = samples.astype(">u2", copy=False)
    return np.ascontiguousarray(samples).view(np.uint8).reshape(samples.shape[0], -1)


def _filter_up(rows: np.ndarray, prior: np.ndarray | None = None) -> np.ndarray:
    """Prefix every row with filter type 2 ("Up") and store row - row above.

    Up is one vectorised subtraction.  On smooth maps it shrinks the output
    as much as Sub (both ~40% smaller than no filter), and Paeth, a few
    percent smaller still, costs ~10x more numpy time and cannot be undone
    row by row with numpy.  Up rows also decode in one vectorised add each.
    ``prior`` is the last row of the previous band (None: the image top,
    where the row above counts as zeros).
    """
    height, stride = rows.shape
    out = np.empty((height, stride + 1), np.uint8)
    out[:, 0] = 2
    if prior is None:
        out[0, 1:] = rows[0]
    else:
        np.subtract(rows[0], prior, out=out[0, 1:])
    np.subtract(rows[1:], rows[:-1], out=out[1:, 1:])  # uint8 arithmetic wraps mod 256, as PNG wants
    return out


def _chunk(kind: bytes, body) -> bytes:
    crc = zlib.crc32(body, zlib.crc32(kind))
    return b"".join((struct.pack(">I", len(body)), kind, body, struct.pack(">I", crc)))


def _text_chunk(key: str, value: str) -> bytes:
    """tEXt chunk for a Latin-1 value, iTXt (UTF-8) when it is not Latin-1."""
    if not isinstance(key, str) or not isinstance(value, str):
        raise TypeError(f"text keys and values must be str, got {key!r}: {value!r}")
    try:
        keyword = key.encode("latin-1")
    except UnicodeEncodeError:
        keyword = b""
    printable = all(32 <= c <= 126 or c >= 161 for c in keyword)
    if not (1 <= len(keyword) <= 79 and printable) or key != key.strip() or "  " in key:
        raise ValueError(f"invalid PNG text keyword {key!r} (1-79 printable Latin-1 characters)")
    if "\0" in value:
        raise ValueError(f"PNG text value for {key!r} contains a NUL character")
    try:
        return _chunk(b"tEXt", keyword + b"\0" + value.encode("latin-1"))
    except UnicodeEncodeError:
        # iTXt: keyword, NUL, compression flag 0, method 0, empty language and
        # translated keyword (each NUL terminated), then UTF-8 text.
        return _chunk(b"iTXt", keyword + b"\0\0\0\0\0" + value.encode("utf-8"))


def to_luminance(array) -> np.ndarray:
    """(H, W) Rec. 709 luminance of an RGB(A) array; gray passes through."""
    a = np.asarray(array, dtype=np.float64)
    if a.ndim == 2:
        return a
    if a.ndim == 3 and a.shape[2] in (1, 2):
        return a[..., 0]  # gray, or gray + alpha
    if a.ndim == 3 and a.shape[2] in (3, 4):
        return a[..., :3] @ REC709
    raise ValueError(f"expected an (H, W), (H, W, 3) or (H, W, 4) array, got shape {a.shape}")
