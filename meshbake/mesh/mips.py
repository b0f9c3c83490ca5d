"""Mip chains that stay right: chart-aware box filtering, renormalised normals, Toksvig roughness.

Contract
- Level sizes follow DDS / D3D: level k is ``max(1, W >> k) x max(1, H >> k)``,
  down to 1x1 (:func:`level_sizes`). A level texel is the 2x2 box of the
  level above (at an odd edge the last pair takes the left-over texel: a 3-wide
  footprint), so every level-0 texel counts in exactly one texel per level.
- Chart-aware (``valid``, the texels holding baked or padded data): a level
  texel averages only its footprint's valid texels (weights carried down the
  chain), so no chart texel takes weight from the background, whatever the
  padding; a texel whose footprint holds no valid texel is the plain box of
  the background. With ``--padding fill`` every texel is valid and this is
  the plain box filter.
- ``mip_chain(image, valid=None)`` -> [level 0 (``image`` itself), level 1,
  ...]: float (H, W) or (H, W, C) arrays.
- ``normal_mips(normals, valid=None)`` -> (levels, lengths): unit vectors
  per level (the mean of the footprint's level-0 unit normals, renormalised)
  and ``|N_avg|``, the length of that mean before renormalising (1 where the
  footprint is flat, < 1 where its normals disagree).
- Toksvig (Toksvig 2005, "Mipmapping Normal Maps", J. Graphics Tools 10(3)):
  a Blinn-Phong lobe of power ``s`` seen through a footprint whose mean normal
  has length ``|N_avg|`` becomes a lobe of power ``s' = ft s`` with
  ``ft = |N_avg| / (|N_avg| + s (1 - |N_avg|))``, i.e.
  ``1/s' = 1/s + (1 - |N_avg|)/|N_avg|``. Roughness ``r`` (glTF's perceptual
  roughness) maps to the lobe by ``alpha = r^2`` and ``s = 2/alpha^2 - 2``
  (Walter et al. 2007; Karis 2013), so with ``v = 1/s'``:
  ``alpha'^2 = 2 v / (1 + 2 v)`` and ``r' = alpha'^(1/2)``.
  ``toksvig_roughness(r, length)`` applies it; exact (r' = r) where
  ``|N_avg| = 1``, and r = 1 stays 1.
- numpy only, no per-texel loops; float32 throughout (each level sums 2x2 to 3x3 texels of the
  level above, so no long sums lose precision), float64 in Toksvig's formula.
"""

from __future__ import annotations

import numpy as np


def level_sizes(width: int, height: int) -> list:
    """[(w, h)] of every level, level 0 first, down to 1x1."""
    out = [(int(width), int(height))]
    while out[-1] != (1, 1):
        w, h = out[-1]
        out.append((max(1, w >> 1), max(1, h >> 1)))
    return out


def _fold(a: np.ndarray, axis: int) -> np.ndarray:
    """Sums of texel pairs along ``axis`` (n -> max(1, n // 2)); an odd last texel joins the last pair."""
    n = a.shape[axis]
    if n == 1:
        return a
    a = np.moveaxis(a, axis, 0)
    out = a[0:n - n % 2:2] + a[1:n - n % 2:2]
    if n % 2:
        out[-1] += a[-1]
    return np.moveaxis(out, 0, axis)


def _box_sum(a: np.ndarray) -> np.ndarray:
    """Sums over each next-level texel's footprint (2x2, 3 wide at an odd edge); the next level's size."""
    return _fold(_fold(a, 0), 1)


def _weighted_chain(image: np.ndarray, valid):
    """Yields (sums, weights, plain means) of every level below 0.

    ``sums`` / ``weights``: the values of the footprint's valid texels and their count; the plain
    means (what a footprint with no valid texel shows) only when some texel is not valid, else None.
    """
    x = np.asarray(image, dtype=np.float32)
    h, w = x.shape[:2]
    if valid is None or np.all(valid):  # the plain box filter
        rows, cols = np.ones(h, dtype=np.float32), np.ones(w, dtype=np.float32)
        while x.shape[:2] != (1, 1):
            x, rows, cols = _box_sum(x), _fold(rows, 0), _fold(cols, 0)
            yield x, np.multiply.outer(rows, cols), None  # a footprint's count: its rows' times its columns'
        return
    count = np.ones((h, w), dtype=np.float32)
    weight = np.asarray(valid, dtype=np.float32)
    sums, plain = (x * weight[..., None] if x.ndim == 3 else x * weight), x
    while sums.shape[:2] != (1, 1):
        sums, weight, plain, count = _box_sum(sums), _box_sum(weight), _box_sum(plain), _box_sum(count)
        yield sums, weight, _div(plain, count)


def _div(sums, w):
    return sums / (w[..., None] if sums.ndim == 3 else w)


def _mean(sums, w, plain):
    if plain is None:
        return _div(sums, w)
    wk = w[..., None] if sums.ndim == 3 else w
    return np.where(wk > 0, sums / np.maximum(wk, 1e-30), plain)


def mip_chain(image: np.ndarray, valid=None) -> list:
    """[level 0, level 1, ..., 1x1]: the chart-aware box means of ``image``."""
    out = [image]
    for sums, w, plain in _weighted_chain(image, valid):
        out.append(_mean(sums, w, plain).astype(np.float32, copy=False))
    return out


def normal_mips(normals: np.ndarray, valid=None) -> tuple:
    """(unit normals per level, |N_avg| per level): renormalised means of the level-0 unit normals."""
    n = np.asarray(normals, dtype=np.float32)
    levels, lengths = [np.asarray(normals, dtype=np.float32)], [np.ones(n.shape[:2], dtype=np.float32)]
    for sums, w, plain in _weighted_chain(n, valid):
        unit, length = _renormalised(sums, w) if plain is None else _renormalised(_mean(sums, w, plain), 1.0)
        levels.append(unit)
        lengths.append(length)
    return levels, lengths


def _renormalised(sums: np.ndarray, count) -> tuple:
    """(sums / |sums|, |sums| / count clipped to [0, 1]) as float32; +Z where the sum vanishes."""
    sums = np.asarray(sums, dtype=np.float32)
    norm = np.sqrt(np.einsum("...i,...i->...", sums, sums))
    length = np.minimum(norm / np.float32(count) if np.isscalar(count) else norm / count, np.float32(1.0))
    zero = length <= 1e-12
    unit = sums / np.maximum(norm, np.float32(1e-30))[..., None]  # not in place: the chain sums on from ``sums``
    if zero.any():
        unit[zero] = (0.0, 0.0, 1.0)
    return unit.astype(np.float32, copy=False), length.astype(np.float32, copy=False)


def toksvig_roughness(roughness: np.ndarray, length: np.ndarray) -> np.ndarray:
    """Roughness widened by Toksvig's factor for mean-normal lengths ``length`` (see the contract)."""
    r = np.clip(np.asarray(roughness, dtype=np.float64), 0.0, 1.0)
    n = np.clip(np.asarray(length, dtype=np.float64), 1e-6, 1.0)
    a2 = r ** 4  # alpha^2, alpha = r^2
    with np.errstate(divide="ignore"):
        inv_s = np.where(a2 < 1.0, a2 / np.maximum(2.0 - 2.0 * a2, 1e-300), np.inf)  # 1/s, s = 2/alpha^2 - 2
    v = inv_s + (1.0 - n) / n
    a2_new = np.where(np.isinf(v), 1.0, 2.0 * v / (1.0 + 2.0 * np.where(np.isinf(v), 0.0, v)))
    return np.sqrt(np.sqrt(np.clip(a2_new, 0.0, 1.0))).astype(np.float32)
