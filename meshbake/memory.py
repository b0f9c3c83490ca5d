"""How much memory this machine has free, for refusing work that cannot fit before it starts."""

from __future__ import annotations

import os


def available_bytes() -> int:
    """Physical memory available now (8 GiB when the platform does not say).

    On Linux, MemAvailable: free pages plus the page cache that can be dropped (a large high
    just read sits in the cache; counting only free pages refused bakes that fit).
    """
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return 8 << 30
