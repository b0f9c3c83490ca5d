"""How much memory this machine has free, for refusing work that cannot fit before it starts."""

from __future__ import annotations

import os


def available_bytes() -> int:
    """Physical memory available now (8 GiB when the platform does not say)."""
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return 8 << 30
