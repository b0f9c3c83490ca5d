"""Decimal numbers in a byte array, parsed exactly and vectorised (for :mod:`meshbake.io.obj`).

Contract
- ``Digits(text)`` wraps uint8 ``text`` for reads of up to 16 digits ending
  anywhere: ``digits.value(end, length)`` -> int64 value of
  ``text[end - length:end]`` (all decimal digits; the caller guarantees it).
  Eight digits are combined at a time with SWAR arithmetic on one uint64
  (digit pairs, quads, octets: three multiply-adds).
- ``parse_floats(text)`` -> float64 array of the whitespace-separated
  numbers in ``text``, or None when a token is not of the plain form
  ``[+-]digits[.digits]`` with at most 15 digits in all (exponents, nan,
  inf, long mantissas): the caller then uses ``np.fromstring``. For the
  plain form the value is M / 10^k with the integer mantissa M < 2^53 and
  10^k exact, one correctly rounded division: bit-identical to strtod,
  which is what ``np.fromstring`` (and so trimesh) uses.
- Whitespace is any byte <= 32 (space, tab, CR, LF once the caller has
  checked the text holds no other control bytes).
"""

from __future__ import annotations

import numpy as np

# Per digit count L (0-8): the low nibbles (a digit's value) of the window's top L bytes
# (little-endian: its last L bytes).
_KEEP = np.array([0] + [0x0F0F0F0F0F0F0F0F & ~((1 << (8 * (8 - n))) - 1) for n in range(1, 9)], dtype=np.uint64)
# x * (1 + k * 2^s) >> s == x * k + (x >> s): one multiply and one shift combine neighbouring lanes.
_STEPS = [(np.uint64(1 + 10 * 2**8), np.uint64(8), np.uint64(0x00FF00FF00FF00FF)),
          (np.uint64(1 + 100 * 2**16), np.uint64(16), np.uint64(0x0000FFFF0000FFFF)),
          (np.uint64(1 + 10000 * 2**32), np.uint64(32), np.uint64(0xFFFFFFFF))]
_P10 = 10 ** np.arange(19, dtype=np.int64)
_P10F = 10.0 ** np.arange(23)
MAX_DIGITS = 15  # mantissas below 2**53


class Digits:
    def __init__(self, text: np.ndarray):
        self.pad = np.concatenate([np.full(8, 48, np.uint8), text])  # a window may start before the text
        # Every byte offset as the start of an (unaligned) little-endian uint64: one gather per read.
        self.words = np.ndarray(buffer=self.pad, dtype="<u8", shape=(len(self.pad) - 7,), strides=(1,))

    def _eight(self, end: np.ndarray, length: np.ndarray) -> np.ndarray:
        x = self.words[end]
        x &= _KEEP[length]
        for mul, shift, mask in _STEPS:  # digit pairs, then quads, then the octet (wrapping multiplies)
            x *= mul
            x >>= shift
            x &= mask
        return x.view(np.int64)

    def value(self, end: np.ndarray, length: np.ndarray) -> np.ndarray:
        """Values of the ``length`` (0-16) digits ending before ``end``."""
        value = self._eight(end, np.minimum(length, 8))
        long_ = np.flatnonzero(length > 8)
        if len(long_):  # 9 to 16 digits: the high ones from the window before
            value[long_] += self._eight(end[long_] - 8, length[long_] - 8) * 100_000_000
        return value


def token_bounds(inside: np.ndarray):
    """(starts, ends) of the runs of True in ``inside`` (which starts and ends False)."""
    edges = np.flatnonzero(inside[1:] != inside[:-1])
    edges += 1
    return edges[0::2].copy(), edges[1::2].copy()  # contiguous: they are gathered with many times


def parse_floats(text: np.ndarray):
    """See the module contract."""
    if len(text) == 0:
        return np.zeros(0)
    if text.max() > 57:  # letters: exponents, nan, inf
        return None
    starts, ends = token_bounds(text > 32)  # the text starts with a blank and ends with a newline
    if len(starts) == 0:  # "v" lines without numbers: the caller counts them per line
        return np.zeros(0)
    first = text[starts]
    neg = first == 45
    signed = neg | (first == 43)
    dots = np.flatnonzero(text == 46)
    if len(dots) == len(starts) and (dots > starts).all() and (dots < ends).all():
        dot = dots  # the usual case: one dot in every token
    else:
        owner = np.searchsorted(starts, dots, side="right") - 1
        if len(dots) and (np.diff(owner) <= 0).any():
            return None  # two dots in a token
        dot = ends.copy()
        dot[owner] = dots
    digits_start = starts + signed
    int_len = dot - digits_start
    frac_len = np.maximum(ends - dot - 1, 0)
    total = int_len + frac_len
    n_digits = np.count_nonzero(text >= 48)
    n_signs = np.count_nonzero(text == 45) + np.count_nonzero(text == 43)
    if (int_len < 0).any() or total.min() < 1 or total.max() > MAX_DIGITS \
            or n_digits != total.sum() or n_signs != signed.sum():
        return None  # not plain [+-]digits[.digits] everywhere
    reader = Digits(text)
    mantissa = reader.value(dot, int_len) * _P10[frac_len] + reader.value(ends, frac_len)
    values = mantissa.astype(np.float64) / _P10F[frac_len]
    np.negative(values, out=values, where=neg)  # -0.0 stays -0.0, as strtod gives
    return values
