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
  file keeps the level's true size. ``compress_many(items, threads)`` encodes
  many levels at once: each is cut into bands of block rows, and with 2M
  texels or more the bands go to a pool of ``threads`` processes (fork; etcpak
  holds the GIL, so threads would take turns); the blocks come out
  row-major, band after band, so the bytes are those of one call per level.
  No pool can be made (no fork, a daemonic worker): encoded in this process.
  ``Encoder``: the same, with levels submitted one by one while the caller
  prepares the next (the numpy work overlaps the encoding).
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

import numpy as np

from meshbake.core import extras

_BAND_BLOCK_ROWS = 64  # 256 texel rows per task
_PARALLEL_TEXELS = 1 << 21  # below this, a process pool costs more than it saves
FORMATS = ("bc4", "bc5", "bc7", "bc7_srgb")


def available() -> bool:
    return extras.available("etcpak")


def require() -> None:
    extras.require("etcpak", "--compress bc needs the etcpak encoder: pip install 'meshbake[compress]'")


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


def _encode(data: bytes, width: int, height: int, fmt: str) -> bytes:
    return _encoder(fmt)(data, width, height)


def _tasks(rgba: np.ndarray, fmt: str) -> list:
    """(bytes, width, rows, fmt) of each band of block rows of one level."""
    rgba = np.asarray(rgba)
    if rgba.ndim != 3 or rgba.shape[2] != 4 or rgba.dtype != np.uint8:
        raise ValueError(f"compress needs (H, W, 4) uint8, got {rgba.shape} {rgba.dtype}")
    if fmt not in FORMATS:
        raise ValueError(f"unknown block format {fmt!r}")
    data = _to_blocks(rgba)
    h, w = data.shape[:2]
    rows = 4 * _BAND_BLOCK_ROWS
    return [(np.ascontiguousarray(data[y:y + rows]).tobytes(), w, min(rows, h - y), fmt) for y in range(0, h, rows)]


def _pool(workers: int):
    """A process pool (etcpak holds the GIL: threads do not run its calls at once), or None."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    if workers < 2 or "fork" not in mp.get_all_start_methods():
        return None
    try:
        return ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("fork"))
    except (OSError, ValueError, AssertionError):  # e.g. inside a daemonic worker
        return None


class Encoder:
    """Levels submitted as they are ready, encoded on a process pool meanwhile (``with Encoder(...)``).

    ``submit(rgba, fmt)`` -> a callable returning the level's blocks; ``texels`` (the work expected)
    chooses between the pool and encoding in this process, at the first call.
    """

    def __init__(self, threads: int | None = None, texels: int = 0):
        from meshbake.core.threads import default_threads

        self._pool = _pool(threads or default_threads()) if texels >= _PARALLEL_TEXELS else None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=exc[0] is not None)

    def submit(self, rgba: np.ndarray, fmt: str):
        tasks = _tasks(rgba, fmt)
        if self._pool is None:
            data = b"".join(_encode(*t) for t in tasks)
            return lambda: data
        futures = [self._pool.submit(_encode, *t) for t in tasks]
        return lambda: b"".join(f.result() for f in futures)


def compress_many(items, threads: int | None = None) -> list:
    """[blocks] of each (rgba, fmt) in ``items``: their bands spread over ``threads`` processes
    (all cores when None) when there is enough work, else encoded here."""
    items = list(items)
    texels = sum(int(np.prod(np.shape(rgba)[:2])) for rgba, _ in items)
    with Encoder(threads, texels) as enc:
        pending = [enc.submit(rgba, fmt) for rgba, fmt in items]
        return [get() for get in pending]


def compress(rgba: np.ndarray, fmt: str, threads: int | None = None) -> bytes:
    """The blocks of one level (``compress_many`` of one item)."""
    return compress_many([(rgba, fmt)], threads)[0]
