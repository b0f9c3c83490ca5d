"""Block compression (BC4, BC5, BC7) with etcpak, the ``meshbake[compress]`` extra.

Contract
- The one module that imports the encoder (``etcpak``, inside functions:
  importing this module costs nothing and needs no extra).
- ``require()``: ``UsageError`` (one line, how to install) when etcpak is not
  importable; called by the settings check before any work.
- The build (``build()`` names it): etcpak's wheels ship SIMD builds
  (``_etcpak_avx512``, ``_avx2``, ``_sse41``) beside the portable one, but
  name them ``*.cpython-37m-*.so``, a suffix only CPython 3.7 imports: on
  any later Python etcpak's own import falls back to the portable build
  (BC7 2.5-3x slower). Their imports are the stable ABI's alone (checked
  with ``nm``: a subset of the portable abi3 build's), so the one this CPU
  runs (etcpak's own choice: archspec's features) is loaded from the
  installed package by its path. It is used only if it encodes a test
  gradient right (its BC5 blocks decode within 16 steps by
  :func:`meshbake.io.bc4.decode`; its BC7 blocks of mode 6 with
  perceptual weights are the portable build's bytes; etcpak 0.9.15's own decoders raise MemoryError); else, or
  without the files, the portable build. Its blocks differ from the portable
  build's (other rounding). Used for BC7 only (2.5-3x faster, the same
  PSNR); BC4 / BC5 stay with the portable build, whose blocks are better
  (0.93 deg p99 on tests/test_dds.py's normal map, the AVX-512 build's 1.15)
  and cheap anyway. ``encoder_module()`` -> the BC7 build's module.
  ``MESHBAKE_ETCPAK_BUILD=portable`` (environment) keeps etcpak's own
  choice, e.g. for a machine where a SIMD build misbehaves.
- Small BC4 / BC5 levels (up to 32x32, the last mips): each block is the
  better of etcpak's and :mod:`meshbake.io.bc4`'s search (least squared
  error; etcpak's blocks there were up to 3 deg off on a normal map's
  slopes, the search's are the format's best, ~1.8 deg at 16^2 and 8^2).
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
  squares and perceptual weights: 41.0 dB on the baked colour of
  tests/test_dds.py with the portable build, 40.9 with the AVX-512 one
  (etcpak's full search 41.0, mode 6 alone 37.2: colour gradients that are
  not on one line in RGB need mode 1's two subsets; without least squares
  30% faster but 40.4 dB, too near the 40 dB target); masks ("bc7", the ORM)
  use mode 6 alone without least squares and with equal channel weights,
  ~3x faster again (their channels vary slowly and independently and are
  data, not colour; 55 dB on ``benchmarks/bench_compress.py``'s ORM, as with
  perceptual weights, which cost 25% more). Mode 5 is never used: etcpak
  0.9.15 crashes on some of its blocks.
"""

from __future__ import annotations

import numpy as np

from meshbake.core import extras

_BAND_BLOCK_ROWS = 64  # 256 texel rows per task
_SEARCH_TEXELS = 32 * 32  # BC4 / BC5 levels up to this: bc4's block search (etcpak's blocks are ~3 deg off there)
_PARALLEL_TEXELS = 1 << 21  # below this, a process pool costs more than it saves
FORMATS = ("bc4", "bc5", "bc7", "bc7_srgb")


def available() -> bool:
    return extras.available("etcpak")


def require() -> None:
    extras.require("etcpak", "--compress bc needs the etcpak encoder: pip install 'meshbake[compress]'")


_SIMD = (("avx512", ("avx512bw", "avx512vl")), ("avx2", ("avx2",)), ("sse41", ("sse4_1",)))
_BUILD = []  # [(name, module)] once chosen


def _simd_module(tag: str, folder: str):
    """etcpak's ``_etcpak_{tag}`` extension loaded from ``folder`` by its path, or None."""
    import importlib.machinery
    import importlib.util
    import os

    name = f"etcpak._etcpak_{tag}"
    files = [f for f in os.listdir(folder) if f.startswith(f"_etcpak_{tag}.") and f.endswith(".so")]
    if not files:
        return None
    loader = importlib.machinery.ExtensionFileLoader(name, os.path.join(folder, files[0]))
    spec = importlib.util.spec_from_file_location(name, loader.path, loader=loader)
    try:
        module = importlib.util.module_from_spec(spec)
        loader.exec_module(module)
    except ImportError:
        return None
    return module


def _reads_back(module, etcpak) -> bool:
    """Whether ``module`` encodes an 8x8 gradient right: its BC5 blocks decode (``bc4.decode``) within 16
    steps, its BC7 blocks of mode 6 (``_mode6``) are the portable build's bytes (the same for every build)."""
    from . import bc4

    ramp = np.linspace(0, 255, 64).reshape(8, 8)
    rgba = np.dstack([ramp, ramp.T, 255 - ramp, np.full((8, 8), 255.0)]).astype(np.uint8)
    data = rgba.tobytes()
    try:
        bc5 = np.frombuffer(module.compress_bc5(data, 8, 8), np.uint8).reshape(-1, 2, 8)
        same7 = module.compress_bc7(data, 8, 8, _mode6(module)) == etcpak.compress_bc7(data, 8, 8, _mode6(etcpak))
    except Exception:  # noqa: BLE001 (any failure: not this build)
        return False
    truth = rgba[..., :2].reshape(2, 4, 2, 4, 2).transpose(0, 2, 1, 3, 4).reshape(4, 16, 2)
    got = np.stack([bc4.decode(bc5[:, c]) for c in (0, 1)], axis=-1)
    return bool(same7 and len(bc5) == 4 and np.abs(got - truth).max() <= 16)


def _mode6(etcpak):
    """Mode 6, perceptual weights, no least squares: the builds' blocks are the same bytes."""
    params = _bc7_params(etcpak, False)
    params.m_perceptual = True
    return params


def _choose():
    import os
    import sys

    import etcpak

    if os.environ.get("MESHBAKE_ETCPAK_BUILD", "").lower() == "portable":
        return "portable", etcpak
    for tag, _ in _SIMD:
        own = sys.modules.get(f"etcpak._etcpak_{tag}")
        if own is not None and getattr(own, "compress_bc7", None) is etcpak.compress_bc7:  # etcpak took it itself
            return tag, etcpak
    try:
        from archspec.cpu import host

        features = host().features
    except Exception:  # noqa: BLE001 (archspec is etcpak's dependency; without it, the portable build)
        features = set()
    for tag, needs in _SIMD:
        if all(f in features for f in needs):
            module = _simd_module(tag, os.path.dirname(etcpak.__file__))
            if module is not None and _reads_back(module, etcpak):
                return tag, module
    return "portable", etcpak


def encoder_module():
    """The etcpak build's module (``etcpak`` itself, or the SIMD build loaded by path): chosen once."""
    if not _BUILD:
        _BUILD.append(_choose())
    return _BUILD[0][1]


def build() -> str:
    """The etcpak build in use: "avx512", "avx2", "sse41" or "portable"."""
    encoder_module()
    return _BUILD[0][0]


def _to_blocks(rgba: np.ndarray) -> np.ndarray:
    h, w = rgba.shape[:2]
    ph, pw = -h % 4, -w % 4
    if ph or pw:
        rgba = np.pad(rgba, ((0, ph), (0, pw), (0, 0)), mode="edge")
    return np.ascontiguousarray(rgba, dtype=np.uint8)


def _encoder(fmt: str):
    import etcpak  # BC4 / BC5: the portable build (the SIMD builds' blocks are worse: 1.15 deg p99, not 0.93)

    if fmt == "bc4":
        return etcpak.compress_bc4
    if fmt == "bc5":
        return etcpak.compress_bc5
    bc7 = encoder_module()
    params = _bc7_params(bc7, fmt == "bc7_srgb")
    return lambda data, w, h: bc7.compress_bc7(data, w, h, params)


def _bc7_params(etcpak, colour: bool):
    """The presets of the contract (never etcpak's default: its mode 5 crashes on some blocks)."""
    params = etcpak.BC7CompressBlockParams()
    params.m_mode_mask = (1 << 6) | (1 << 1) if colour else 1 << 6
    params.m_max_partitions = 1 if colour else 0
    params.m_try_least_squares = colour
    params.m_perceptual = colour  # a mask's channels are data: equal weights (and 25% faster)
    return params


def _encode(data: bytes, width: int, height: int, fmt: str) -> bytes:
    return _encoder(fmt)(data, width, height)


def _searched(rgba: np.ndarray, fmt: str, encoded: bytes) -> bytes:
    """The blocks of a small BC4 / BC5 level: :mod:`meshbake.io.bc4`'s search, or etcpak's where better."""
    from . import bc4

    if fmt == "bc4":
        return bc4.encode(rgba[..., 0], np.frombuffer(encoded, np.uint8)).tobytes()
    return bc4.encode_bc5(rgba, np.frombuffer(encoded, np.uint8)).tobytes()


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

        encoder_module()  # chosen before the pool forks: the workers inherit it
        self._pool = _pool(threads or default_threads()) if texels >= _PARALLEL_TEXELS else None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=exc[0] is not None)

    def submit(self, rgba: np.ndarray, fmt: str):
        tasks = _tasks(rgba, fmt)
        if fmt in ("bc4", "bc5") and rgba.shape[0] * rgba.shape[1] <= _SEARCH_TEXELS:
            data = _searched(_to_blocks(rgba), fmt, b"".join(_encode(*t) for t in tasks))
            return lambda: data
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
