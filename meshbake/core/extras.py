"""Optional parts (extras): whether one is installed, and the one-line error that names it when it is needed."""

from __future__ import annotations

import importlib.util

from .errors import UsageError


def available(module: str) -> bool:
    """Whether ``module`` can be imported (found, and not blocked as ``sys.modules[module] = None``)."""
    import sys

    if module in sys.modules:
        return sys.modules[module] is not None
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def require(module: str, message: str) -> None:
    """``UsageError(message)`` (which names the extra) unless ``module`` is available."""
    if not available(module):
        raise UsageError(message)
