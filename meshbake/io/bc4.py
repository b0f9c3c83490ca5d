"""BC4 / BC5 blocks searched in numpy: the small mip levels, where one block spans a whole slope.

Contract
- ``encode(values, others=None)`` -> BC4 blocks (N x 8 bytes, row-major) of an
  (H, W) uint8 level whose sides are multiples of 4; ``others``: blocks of
  the same level from another encoder (etcpak's), of which each block keeps
  the one with the smaller squared error, so the result is never worse.
  ``encode_bc5(rg, others=None)``: BC5 = the BC4 blocks of R then G per block.
- The search: for each block, every endpoint pair (r0, r1) with one endpoint
  within ``w`` steps of the block's minimum and the other within ``w`` of its
  maximum (``w`` = ``WINDOW`` + a fifth of the block's own range, rounded up
  to a multiple of 4: an optimal endpoint lies up to about one palette step,
  a seventh of the range, outside it; blocks of one ``w`` are searched
  together; above ``EXHAUSTIVE`` steps, every sixth of the window first, then
  every pair within two of those strides of the best), in both orders (r0 > r1: the 8-value palette;
  r0 <= r1: 6 values plus 0 and 255), each texel taking its nearest palette
  value; the pair of least squared error wins. Palettes as D3D's BC4_UNORM
  (interpolated in float: ``palettes``), which is what decoders compute.
- ``decode(blocks)`` -> (N, 16) values of BC4 blocks (the same palettes).
- Cost: (2 w + 1)^2 x 2 pairs x 16 texels x 8 values per block; meant
  for levels of up to a few hundred blocks (:mod:`meshbake.io.bc` uses it
  below 32x32). numpy only, no per-block Python loop.
"""

from __future__ import annotations

import numpy as np

WINDOW = 4
EXHAUSTIVE = 24  # windows up to this are searched pair by pair; wider ones coarse to fine (15x fewer pairs)
_STEP_VALUES = 1 << 22  # (blocks, pairs, 16, 8) float32 temporaries per step: 16 MB


def palettes(r0: np.ndarray, r1: np.ndarray) -> np.ndarray:
    """(..., 8) float32 palettes of endpoint pairs (D3D BC4_UNORM)."""
    a, b = np.asarray(r0, np.float32)[..., None], np.asarray(r1, np.float32)[..., None]
    k = np.arange(8, dtype=np.float32)
    eight = ((8 - k) * a + (k - 1) * b) / 7
    six = ((6 - k) * a + (k - 1) * b) / 5
    six = np.where(k == 6, 0.0, np.where(k == 7, 255.0, six))
    out = np.where(a > b, eight, six).astype(np.float32)
    out[..., 0], out[..., 1] = a[..., 0], b[..., 0]
    return out


def _blocks(level: np.ndarray) -> np.ndarray:
    """(H, W) -> (N, 16) texels of each 4x4 block, blocks row-major, texels row-major."""
    h, w = level.shape
    return level.reshape(h // 4, 4, w // 4, 4).transpose(0, 2, 1, 3).reshape(-1, 16)


def _windows(v: np.ndarray) -> np.ndarray:
    """Each block's own window, rounded up to a multiple of 4 (blocks of one window are searched together)."""
    w = WINDOW + -(-(v.max(axis=1) - v.min(axis=1)) // 5)
    return -(-w // 4) * 4


def _candidates(v: np.ndarray, w: int, stride: int = 1) -> tuple:
    """(r0, r1) of every pair searched, (N, C) int each."""
    d = np.arange(-w, w + 1, stride)
    lo = np.clip(v.min(axis=1)[:, None] + d, 0, 255)
    hi = np.clip(v.max(axis=1)[:, None] + d, 0, 255)
    a = np.repeat(hi, len(d), axis=1)
    b = np.tile(lo, (1, len(d)))
    return np.concatenate([a, b], axis=1), np.concatenate([b, a], axis=1)


def _around(r0: np.ndarray, r1: np.ndarray, reach: int) -> tuple:
    """Every pair within ``reach`` steps of each block's (r0, r1), in the same order (N, C) int each."""
    d = np.arange(-reach, reach + 1)
    a = np.clip(r0[:, None] + d, 0, 255)
    b = np.clip(r1[:, None] + d, 0, 255)
    return np.repeat(a, len(d), axis=1), np.tile(b, (1, len(d)))


def _fit(v: np.ndarray, r0: np.ndarray, r1: np.ndarray) -> tuple:
    """(squared error (N, C), indices (N, C, 16)) of each pair, texels at their nearest palette value."""
    err = (v[:, None, :, None].astype(np.float32) - palettes(r0, r1)[:, :, None, :]) ** 2
    idx = err.argmin(axis=3)
    return np.take_along_axis(err, idx[..., None], axis=3)[..., 0].sum(axis=2), idx


def _pack(r0: np.ndarray, r1: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """(N, 8) uint8 blocks: r0, r1, then 16 3-bit indices, texel 0 in the lowest bits."""
    bits = (idx.astype(np.uint64) << (np.uint64(3) * np.arange(16, dtype=np.uint64))).sum(axis=1, dtype=np.uint64)
    out = np.empty((len(r0), 8), dtype=np.uint8)
    out[:, 0], out[:, 1] = r0, r1
    out[:, 2:] = ((bits[:, None] >> (np.uint64(8) * np.arange(6, dtype=np.uint64))) & np.uint64(255)).astype(np.uint8)
    return out


def decode(blocks: np.ndarray) -> np.ndarray:
    """(N, 8) uint8 BC4 blocks -> (N, 16) float32 values in [0, 255]."""
    b = np.asarray(blocks, dtype=np.uint8).reshape(-1, 8)
    bits = (b[:, 2:].astype(np.uint64) << (np.uint64(8) * np.arange(6, dtype=np.uint64))).sum(axis=1, dtype=np.uint64)
    idx = (bits[:, None] >> (np.uint64(3) * np.arange(16, dtype=np.uint64))) & np.uint64(7)
    return np.take_along_axis(palettes(b[:, 0], b[:, 1]), idx.astype(np.intp), axis=1)


def _search(v: np.ndarray, w: int) -> tuple:
    """(blocks (N, 8), squared errors (N,)) of the best pair of each block."""
    stride = 1 if w <= EXHAUSTIVE else w // 6
    r0, r1 = _candidates(v, w, stride)
    err, idx = _fit(v, r0, r1)
    if stride > 1:  # the wide windows of steep blocks: a coarse grid, then every pair around its best
        best = err.argmin(axis=1)
        pick = np.arange(len(v))
        r0, r1 = _around(r0[pick, best], r1[pick, best], 2 * stride)
        err, idx = _fit(v, r0, r1)
    best = err.argmin(axis=1)
    pick = np.arange(len(v))
    return _pack(r0[pick, best], r1[pick, best], idx[pick, best]), err[pick, best]


def encode(values: np.ndarray, others=None) -> np.ndarray:
    """(N, 8) uint8 BC4 blocks of an (H, W) uint8 level (sides multiples of 4); see the contract."""
    v = _blocks(np.asarray(values, dtype=np.uint8)).astype(np.int32)
    blocks, mine = np.zeros((len(v), 8), np.uint8), np.zeros(len(v), np.float32)
    windows = _windows(v) if len(v) else np.zeros(0, int)
    for w in np.unique(windows):  # a flat block searches 8 pairs' steps, not the steepest block's
        group = np.flatnonzero(windows == w)
        step = max(1, _STEP_VALUES // (2 * (2 * int(w) + 1) ** 2 * 128))
        for i in range(0, len(group), step):
            pick = group[i:i + step]
            blocks[pick], mine[pick] = _search(v[pick], int(w))
    if others is not None:
        other = np.asarray(others, dtype=np.uint8).reshape(-1, 8)
        theirs = ((decode(other) - v) ** 2).sum(axis=1)
        blocks = np.where((theirs < mine)[:, None], other, blocks)
    return blocks


def encode_bc5(rg: np.ndarray, others=None) -> np.ndarray:
    """(N, 16) uint8 BC5 blocks of an (H, W, >= 2) uint8 level: R's BC4 block, then G's."""
    other = None if others is None else np.asarray(others, dtype=np.uint8).reshape(-1, 2, 8)
    r = encode(rg[..., 0], None if other is None else other[:, 0])
    g = encode(rg[..., 1], None if other is None else other[:, 1])
    return np.concatenate([r, g], axis=1)
