"""PNG (and other image) reading for :mod:`meshbake.io.png`; see its docstring for the contract.

Split from the writer by concern: 16-bit PNGs are decoded here at full precision (Pillow
truncates 16-bit colour to 8 bits); everything else goes through Pillow.
"""

from __future__ import annotations

import io
import struct
import zlib
from pathlib import Path

import numpy as np

from meshbake.core.errors import InputError

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_STORED_CHANNELS = {0: 1, 2: 3, 3: 3, 4: 2, 6: 4}  # IHDR colour type -> channels
_VALID_DEPTHS = {0: (1, 2, 4, 8, 16), 2: (8, 16), 3: (1, 2, 4, 8), 4: (8, 16), 6: (8, 16)}


class _Undecodable(ValueError):
    """Internal: the bytes are not a valid image; read_png adds the file name."""


def read_png(path) -> tuple[np.ndarray, dict]:
    """Read a PNG (or any image Pillow opens) as float64 in [0, 1] plus info."""
    return read_png_bytes(_read_file(Path(path)), path)


def read_png_bytes(data: bytes, name="image", levels=False, gray_alpha=False) -> tuple[np.ndarray, dict]:
    """``read_png`` of bytes already in memory (an image embedded in a GLB); ``name`` is for errors.
    ``levels``: the stored integer samples (0 .. 2^bit_depth - 1) instead of floats, except for a float
    image (Pillow's mode F), which stays float in [0, 1]. ``gray_alpha``: a gray + alpha image keeps its
    alpha, as (H, W, 2) (a texture's alpha is coverage)."""
    try:
        if data.startswith(PNG_SIGNATURE):
            return _read_png_bytes(data, levels, gray_alpha)
        return _read_with_pillow(data, None, levels, gray_alpha)
    except _Undecodable as exc:
        raise InputError(f"{name}: not a decodable image ({exc})") from None


def _read_file(path: Path) -> bytes:
    from meshbake.core.paths import regular_file

    if path.exists() and not path.is_dir():
        regular_file(path, "image")  # a FIFO or a device could block the read forever
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory, not an image") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror or exc})") from None


def _read_png_bytes(data: bytes, levels=False, gray_alpha=False) -> tuple[np.ndarray, dict]:
    chunks = _parse_chunks(data)
    width, height, depth, color_type, interlaced = _parse_ihdr(chunks)
    info = {
        "bit_depth": 16 if depth == 16 else 8,
        "channels": _STORED_CHANNELS[color_type],
        "text": _parse_text(chunks),
        "width": width,
        "height": height,
    }
    if color_type == 3 and any(kind == b"tRNS" for kind, _ in chunks):
        info["channels"] = 4
    _check_declared_size(chunks, width, height, depth, color_type)
    if depth != 16 or (interlaced and color_type == 0):
        # Pillow reads these at full precision (16-bit gray as mode I;16).
        array, _ = _read_with_pillow(data, info, levels, gray_alpha)
        return array, info
    if interlaced:
        raise _Undecodable("interlaced 16-bit colour PNGs are not supported; re-save it non-interlaced")
    channels = _STORED_CHANNELS[color_type]
    idat = b"".join(body for kind, body in chunks if kind == b"IDAT")
    rows = _unfilter(_inflate(idat, height, width * channels * 2 + 1), 2 * channels)
    samples = rows.view(">u2").reshape(height, width, channels)
    if channels == 1 or (channels == 2 and not gray_alpha):
        samples = samples[..., 0]  # gray, or gray + alpha with the alpha dropped
    return samples if levels else _to_float(samples, 65535), info


def _parse_chunks(data: bytes) -> list[tuple[bytes, memoryview]]:
    """Split a PNG into (type, body) pairs up to IEND, checking every CRC."""
    view, pos, chunks = memoryview(data), len(PNG_SIGNATURE), []
    while True:
        if pos + 12 > len(data):
            raise _Undecodable("truncated PNG: no IEND chunk")
        length, kind = struct.unpack_from(">I4s", data, pos)
        end = pos + 8 + length
        if end + 4 > len(data):
            raise _Undecodable(f"truncated PNG: {kind.decode('latin-1')} chunk cut short")
        body = view[pos + 8 : end]
        if zlib.crc32(body, zlib.crc32(kind)) != struct.unpack_from(">I", data, end)[0]:
            raise _Undecodable(f"CRC mismatch in {kind.decode('latin-1')} chunk: the file is corrupt")
        chunks.append((kind, body))
        if kind == b"IEND":
            return chunks
        pos = end + 4


def _parse_ihdr(chunks) -> tuple[int, int, int, int, bool]:
    kind, body = chunks[0]
    if kind != b"IHDR" or len(body) != 13:
        raise _Undecodable("PNG does not start with a valid IHDR chunk")
    width, height, depth, color_type, compression, filter_method, interlace = struct.unpack(">IIBBBBB", body)
    if width == 0 or height == 0 or depth not in _VALID_DEPTHS.get(color_type, ()):
        raise _Undecodable(f"invalid IHDR ({width}x{height}, bit depth {depth}, colour type {color_type})")
    if compression != 0 or filter_method != 0 or interlace > 1:
        raise _Undecodable("unknown compression, filter or interlace method in IHDR")
    return width, height, depth, color_type, bool(interlace)


# Deflate expands at most ~1032:1, so IDAT of n bytes holds at most ~1032 n bytes of scanlines.
_DEFLATE_MAX_RATIO = 1032


def _check_declared_size(chunks, width, height, depth, color_type) -> None:
    """Before decoding: the declared size must fit in the data present and in memory."""
    row = (width * _STORED_CHANNELS[color_type] * depth + 7) // 8 + 1
    idat = sum(len(body) for kind, body in chunks if kind == b"IDAT")
    if idat * _DEFLATE_MAX_RATIO + 4096 < height * row:
        raise _Undecodable(f"declares {width}x{height} pixels, but its {idat} bytes of image data cannot hold "
                           "them (truncated or corrupt)")
    check_room(width, height, 4)


def check_room(width: int, height: int, channels: int) -> None:
    """Refuse an image whose decoded float64 array (plus the raw samples) would not fit in memory."""
    from meshbake.core.memory import available_bytes

    need = width * height * channels * (8 + 2) + (64 << 20)
    have = available_bytes()
    if need > 0.9 * have:
        raise _Undecodable(f"{width}x{height} pixels need about {need / 2**30:.1f} GiB to decode, more than "
                           f"the {have / 2**30:.1f} GiB available")


def _parse_text(chunks) -> dict[str, str]:
    """tEXt, zTXt and iTXt chunks as a dict; a malformed one is skipped."""
    text = {}
    for kind, body in chunks:
        if kind not in (b"tEXt", b"zTXt", b"iTXt"):
            continue
        try:
            key, _, rest = bytes(body).partition(b"\0")
            if kind == b"tEXt":
                value = rest.decode("latin-1")
            elif kind == b"zTXt":
                value = zlib.decompress(rest[1:]).decode("latin-1")
            else:
                compressed, rest = rest[0], rest[2:]
                rest = rest.split(b"\0", 2)[2]  # skip language tag and translated keyword
                value = (zlib.decompress(rest) if compressed else rest).decode("utf-8")
            text[key.decode("latin-1")] = value
        except (IndexError, ValueError, zlib.error):
            continue
    return text


def _inflate(idat: bytes, height: int, row_bytes: int) -> np.ndarray:
    """Inflate IDAT into (height, row_bytes) uint8; row_bytes includes the filter byte."""
    expected = height * row_bytes
    try:
        raw = zlib.decompressobj().decompress(idat, expected)
    except zlib.error as exc:
        raise _Undecodable(f"corrupt image data: {exc}") from None
    if len(raw) < expected:
        raise _Undecodable(f"truncated image data: {len(raw)} of {expected} bytes")
    return np.frombuffer(raw, np.uint8).reshape(height, row_bytes)


def _unfilter(filtered: np.ndarray, bpp: int) -> np.ndarray:
    """Undo PNG filtering; returns (H, row bytes) uint8.  bpp = bytes per pixel."""
    kinds = filtered[:, 0]
    if kinds.max() > 4:
        row = int(np.argmax(kinds > 4))
        raise _Undecodable(f"invalid filter type {kinds[row]} in row {row}")
    data = filtered[:, 1:]
    if kinds.max() <= 2:
        return _unfilter_rows(kinds, data, bpp)
    return _unfilter_wavefront(kinds, data, bpp)


def _unfilter_rows(kinds: np.ndarray, data: np.ndarray, bpp: int) -> np.ndarray:
    """None/Sub/Up rows: each row is one vectorised numpy operation."""
    out = np.empty_like(data)
    prior = np.zeros(data.shape[1], np.uint8)
    for y, kind in enumerate(kinds):
        if kind == 0:
            out[y] = data[y]
        elif kind == 1:  # running sum along each byte lane, wrapping mod 256
            out[y] = np.cumsum(data[y].reshape(-1, bpp), axis=0, dtype=np.uint8).reshape(-1)
        else:
            np.add(data[y], prior, out=out[y])
        prior = out[y]
    return out


def _unfilter_wavefront(kinds: np.ndarray, data: np.ndarray, bpp: int) -> np.ndarray:
    """Any mix of the 5 filters, one anti-diagonal of pixels at a time.

    Average and Paeth need the reconstructed pixel to the left, so a row
    cannot be undone with one numpy call.  Pixel (y, x) depends only on
    (y, x-1), (y-1, x) and (y-1, x-1), so all pixels with the same y + x can
    be undone together: W + H - 1 numpy steps instead of W * H Python ones.
    """
    height, width = data.shape[0], data.shape[1] // bpp
    filtered = data.reshape(height * width, bpp)
    out = np.empty_like(filtered)
    # The last three anti-diagonals, indexed by row + 1 so that the row above
    # the image (and the column left of it, never written) reads as zeros.
    diagonals = np.zeros((3, height + 1, bpp), np.int16)
    kinds = kinds.astype(np.intp)[:, None]
    step = max(width - 1, 1)  # flat-index step along an anti-diagonal
    for t in range(height + width - 1):
        y0, y1 = max(0, t - width + 1), min(height - 1, t)
        previous, before = diagonals[(t - 1) % 3], diagonals[(t - 2) % 3]
        a = previous[y0 + 1 : y1 + 2]  # left: (y, x-1) lies on diagonal t-1
        b = previous[y0 : y1 + 1]  # up: (y-1, x), also on diagonal t-1
        c = before[y0 : y1 + 1]  # up-left: (y-1, x-1) on diagonal t-2
        pa, pb, pc = np.abs(b - c), np.abs(a - c), np.abs(a + b - 2 * c)
        paeth = np.where((pa <= pb) & (pa <= pc), a, np.where(pb <= pc, b, c))
        predicted = np.choose(kinds[y0 : y1 + 1], (0, a, b, (a + b) >> 1, paeth))
        pixels = slice(t + y0 * (width - 1), t + y1 * (width - 1) + 1, step)
        value = (filtered[pixels] + predicted) & 255
        diagonals[t % 3, y0 + 1 : y1 + 2] = value
        out[pixels] = value
    return out.reshape(height, width * bpp)


def _read_with_pillow(data: bytes, png_info: dict | None, levels=False, gray_alpha=False) -> tuple[np.ndarray, dict]:
    """Decode with Pillow; png_info (from IHDR) overrides the guessed info."""
    import warnings

    from PIL import Image  # deferred: the PNG fast path does not need Pillow

    try:
        with warnings.catch_warnings(), Image.open(io.BytesIO(data)) as im:
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)  # check_room decides instead
            if png_info is None:
                check_room(im.size[0], im.size[1], 4)
            im.load()
            array, depth = _pillow_to_float(im, levels, gray_alpha)
            # A palette image is reported with the channels it expands to.
            bands = len(im.getbands()) if im.mode not in ("P", "PA") else array.shape[2]
    except (MemoryError, _Undecodable):
        raise
    except Image.UnidentifiedImageError:
        raise _Undecodable("empty file" if not data else "not a format Pillow recognises") from None
    except Exception as exc:  # Pillow raises many types for bad data
        detail = str(exc) or type(exc).__name__
        raise _Undecodable(detail.splitlines()[0]) from None
    info = png_info or {
        "bit_depth": depth,
        "channels": bands,
        "text": {},
        "width": array.shape[1],
        "height": array.shape[0],
    }
    return array, info


def _pillow_to_float(im, levels=False, gray_alpha=False) -> tuple[np.ndarray, int]:
    """A loaded Pillow image as float64 in [0, 1] (``levels``: its integer samples) and its bits per sample
    (``gray_alpha``: LA stays (H, W, 2))."""
    scaled = (lambda a, top: a) if levels else _to_float
    mode = im.mode
    if mode.startswith("I;16") or mode == "I":
        # 16-bit gray (I;16), or Pillow's 32-bit int mode: clip, as it may
        # hold values outside 0..65535.
        return np.clip(scaled(np.asarray(im), 65535), 0, 65535 if levels else 1.0), 16
    if mode == "F":
        return np.clip(np.asarray(im, np.float64), 0.0, 1.0), 16
    if mode in ("LA", "La") and gray_alpha:
        return scaled(np.asarray(im.convert("LA")), 255), 8
    if mode in ("1", "L", "LA", "La"):
        return scaled(np.asarray(im.convert("L")), 255), 8
    # tRNS counts as alpha only for palettes, as channels are reported so.
    has_alpha = mode in ("RGBA", "RGBa", "PA") or (mode == "P" and "transparency" in im.info)
    target = "RGBA" if has_alpha else "RGB"
    rgb = im if im.mode == target else im.convert(target)  # convert would copy an image already so
    return scaled(np.asarray(rgb), 255), 8


def _to_float(samples: np.ndarray, max_value: int) -> np.ndarray:
    return np.divide(samples, max_value, dtype=np.float64)


# ------------------------------------------------------------------- helpers
