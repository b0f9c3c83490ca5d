"""Block compression (BC4, BC5, BC7) with etcpak, the ``meshbake[compress]`` extra.

Contract
- The one module that imports the encoder (``etcpak``, inside functions:
  importing this module costs nothing and needs no extra).
- ``require()``: ``UsageError`` (one line, how to install) when etcpak is not
  importable; called by the settings check before any work.
- ``compress(rgba, fmt, threads=None)`` -> the blocks of one level: ``rgba``
  is (H, W, 4) uint8; "bc4" encodes R, "bc5" R and G, "bc7"/"bc7_srgb" RGBA
  (the sRGB flag lives in the DDS header, the data is the same). A side that
  is not a multiple of 4 (the last mips) is edge-replicated up to one; the
  file keeps the level's true size. Large levels are cut into bands of block
  rows encoded on a thread pool (etcpak releases the GIL); the blocks come
  out row-major, band after band, so the bytes are those of one call.
- BC7 presets (etcpak's full mode search is 4-8x slower): colour
  ("bc7_srgb") tries modes 6 and 1 (its first partition pattern) with least
  squares: 41.2 dB on the baked colour of tests/test_dds.py, where etcpak's
  full search gives 41.0 and mode 6 alone 36.9 (colour gradients that are not
  on one line in RGB need mode 1's two subsets); masks ("bc7", the ORM) use
  mode 6 alone without least squares, ~2.5x faster again (their channels
  vary slowly and independently; 55 dB on ``benchmarks/bench_compress.py``'s
  ORM). Mode 5 is never used: etcpak 0.9.15 crashes on some of its blocks.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from meshbake.core.errors import UsageError

_BAND_BLOCK_ROWS = 64  # 256 texel rows per task
FORMATS = ("bc4", "bc5", "bc7", "bc7_srgb")


def available() -> bool:
    try:
        import etcpak  # noqa: F401
    except ImportError:
        return False
    return True


def require() -> None:
    if not available():
        raise UsageError("--compress bc needs the etcpak encoder: pip install 'meshbake[compress]'")


def _to_blocks(rgba: np.ndarray) -> np.ndarray:
    h, w = rgba.shape[:2]
    ph, pw = -h % 4, -w % 4
    if ph or pw:
        rgba = np.pad(rgba, ((0, ph), (0, pw), (0, 0)), mode="edge")
    return np.ascontiguousarray(rgba, dtype=np.uint8)


def _encoder(fmt: str):
    import etcpak

    if fmt == "bc4":
        return etcpak.compress_bc4
    if fmt == "bc5":
        return etcpak.compress_bc5
    params = etcpak.BC7CompressBlockParams()
    colour = fmt == "bc7_srgb"
    params.m_mode_mask = (1 << 6) | (1 << 1) if colour else 1 << 6
    params.m_max_partitions = 1 if colour else 0
    params.m_try_least_squares = colour
    return lambda data, w, h: etcpak.compress_bc7(data, w, h, params)


def compress(rgba: np.ndarray, fmt: str, threads: int | None = None) -> bytes:
    if fmt not in FORMATS:
        raise ValueError(f"unknown block format {fmt!r}")
    rgba = np.asarray(rgba)
    if rgba.ndim != 3 or rgba.shape[2] != 4 or rgba.dtype != np.uint8:
        raise ValueError(f"compress needs (H, W, 4) uint8, got {rgba.shape} {rgba.dtype}")
    data = _to_blocks(rgba)
    h, w = data.shape[:2]
    encode = _encoder(fmt)
    rows = 4 * _BAND_BLOCK_ROWS
    if h <= rows or threads == 1:
        return encode(data.tobytes(), w, h)
    bands = [data[y:y + rows] for y in range(0, h, rows)]
    from meshbake.core.threads import default_threads

    with ThreadPoolExecutor(max_workers=threads or default_threads()) as pool:
        parts = pool.map(lambda b: encode(np.ascontiguousarray(b).tobytes(), w, b.shape[0]), bands)
        return b"".join(parts)
