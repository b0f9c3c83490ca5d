"""Checks on the values users pass, shared by the library and the CLI.

Contract
- ``integer(name, value, lo, hi)`` -> int: a true integer (not bool, not
  1.5, not "x") within [lo, hi], else ``UsageError`` naming the option.
- ``number(name, value, lo=None, hi=None, positive=False)`` -> float: a
  finite real number (not bool, NaN or inf) within the bounds (``lo``/``hi``
  inclusive; ``positive`` excludes 0). Bounds keep every computation finite
  in float32, so nothing overflows into inf or NaN downstream.
- ``choice(name, value, options)`` -> str; ``mesh_source(name, value)``:
  a path, a ``trimesh.Trimesh`` or ``trimesh.Scene`` (or ``extra`` types).
- ``LIMIT`` is the largest magnitude accepted for a scale-like option:
  far inside float32's range (3.4e38) even after squaring map gradients.
"""

from __future__ import annotations

import math
import numbers
import os

import numpy as np

from .errors import UsageError

LIMIT = 1e12


def integer(name: str, value, lo: int | None = None, hi: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise UsageError(f"{name} must be a whole number, got {value!r}")
    value = int(value)
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise UsageError(f"{name} must be {_range(lo, hi)}, got {value}")
    return value


def number(name: str, value, lo: float | None = None, hi: float | None = None, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise UsageError(f"{name} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise UsageError(f"{name} must be a finite number, got {value}")
    if positive and value <= 0:
        raise UsageError(f"{name} must be greater than 0, got {value:g}")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise UsageError(f"{name} must be {_range(lo, hi)}, got {value:g}")
    return value


def choice(name: str, value, options) -> str:
    if not isinstance(value, str) or value not in options:
        raise UsageError(f"{name} must be one of {', '.join(options)}, got {value!r}")
    return value


def mesh_source(name: str, value, extra=()) -> None:
    import trimesh

    if isinstance(value, (str, os.PathLike, trimesh.Trimesh, trimesh.Scene) + tuple(extra)):
        return
    raise UsageError(f"{name} must be a file path or a trimesh mesh, got {type(value).__name__}")


def image(name: str, value, channels: int | None = None) -> np.ndarray:
    """A finite (H, W) array (``channels`` None) or (H, W, channels) array of numbers, as float64."""
    if isinstance(value, (str, bytes, os.PathLike)) or value is None:
        raise UsageError(f"{name} must be an array, got {type(value).__name__}")
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise UsageError(f"{name} must be an array of numbers, got {type(value).__name__}") from None
    want = 2 if channels is None else 3
    if a.ndim != want or (channels is not None and a.shape[2] != channels) or 0 in a.shape:
        shape = "(H, W)" if channels is None else f"(H, W, {channels})"
        raise UsageError(f"{name} must be a {shape} array, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise UsageError(f"{name} has NaN or infinite values")
    return a


def _range(lo, hi) -> str:
    if lo is not None and hi is not None:
        return f"between {lo:g} and {hi:g}"
    return f">= {lo:g}" if lo is not None else f"<= {hi:g}"


MAX_SIZE = 16384  # texels per side of a map


def parse_size(size) -> tuple:
    """N, (W, H), "N" or "WxH" -> (W, H), validated."""
    if isinstance(size, str):
        parts = size.lower().split("x")
        try:
            vals = [int(p) for p in parts]
        except ValueError:
            raise UsageError(f"--size: expected N or WxH, got {size!r}") from None
        size = vals[0] if len(vals) == 1 else tuple(vals)
    if isinstance(size, (int, np.integer)) and not isinstance(size, bool):
        size = (size, size)
    if not isinstance(size, (tuple, list)) or len(size) != 2:
        raise UsageError(f"size: expected N or WxH, got {size!r}")
    w, h = (integer("size", s) for s in size)
    if not (0 < w <= MAX_SIZE and 0 < h <= MAX_SIZE):
        raise UsageError(f"size {w}x{h} out of range: each side must be 1 to {MAX_SIZE}")
    return w, h
