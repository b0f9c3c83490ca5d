"""How much memory this process may still use, for refusing work that cannot fit before it starts.

Contract
- ``available_bytes()`` is the smallest of: the machine's available memory
  (``MemAvailable``), the room left under the process's address-space limit
  (``RLIMIT_AS``, as ``ulimit -v`` sets it), and the room left under the
  memory limit of every cgroup the process is in (v2 ``memory.max``, v1
  ``memory.limit_in_bytes``: the container limit of a build farm).
- Unknown or unlimited sources are skipped; 8 GiB when nothing is known.
- ``keep_freed_memory()``: with glibc, freed memory stays in the process
  for the next allocation (``mallopt(M_TOP_PAD, 256 MiB)``) instead of
  going back to the system. The per-sample stages allocate and free
  megabytes of numpy temporaries per band; fresh pages from the system are
  page faults, and on a virtual machine they made a bake about a quarter
  slower. It changes nothing but speed and how much the process keeps
  after a bake (at most the pad above its peak). Once per process, from
  :func:`meshbake.bake` and the command line; ``MESHBAKE_KEEP_MEMORY=0``
  leaves the allocator alone; a no-op without glibc.
"""

from __future__ import annotations

import os
from pathlib import Path

_UNLIMITED = 1 << 60
_TOP_PAD = 256 << 20
_kept = []  # [True] once keep_freed_memory has run


def keep_freed_memory() -> bool:
    """Whether glibc's allocator now keeps freed memory (see the contract)."""
    if _kept:
        return _kept[0]
    _kept.append(False)
    if os.environ.get("MESHBAKE_KEEP_MEMORY", "1") == "0" or not os.uname().sysname == "Linux":
        return False
    import ctypes

    try:
        mallopt = ctypes.CDLL(None).mallopt  # the process's own C library
    except (OSError, AttributeError):  # not glibc (musl has no mallopt)
        return False
    _kept[0] = bool(mallopt(-2, _TOP_PAD))  # -2: M_TOP_PAD
    return _kept[0]


def available_bytes() -> int:
    rooms = [r for r in (_physical(), _address_space(), cgroup_room()) if r is not None]
    return max(0, min(rooms)) if rooms else 8 << 30


def _meminfo(key: str, path="/proc/meminfo"):
    try:
        for line in Path(path).read_text().splitlines():
            if line.startswith(key + ":"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _physical():
    avail = _meminfo("MemAvailable")
    if avail is not None:
        return avail
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def _address_space():
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    except (ImportError, ValueError, OSError):
        return None
    if soft == resource.RLIM_INFINITY or soft >= _UNLIMITED:
        return None
    used = _meminfo("VmSize", "/proc/self/status") or 0
    return soft - used


def _read_int(path: Path):
    try:
        text = path.read_text().strip()
    except OSError:
        return None
    if text == "max":
        return None
    try:
        value = int(text)
    except ValueError:
        return None
    return None if value >= _UNLIMITED else value


def cgroup_room(proc_cgroup="/proc/self/cgroup", root="/sys/fs/cgroup"):
    """Bytes left under the tightest cgroup memory limit on the way up from this process's cgroup."""
    try:
        lines = Path(proc_cgroup).read_text().splitlines()
    except OSError:
        return None
    root, rooms = Path(root), []
    for line in lines:
        parts = line.split(":", 2)
        if len(parts) != 3:
            continue
        _, controllers, rel = parts
        if controllers == "":  # v2 unified hierarchy
            base, limit, usage = root if (root / "cgroup.controllers").exists() else root / "unified", \
                "memory.max", "memory.current"
        elif "memory" in controllers.split(","):
            base, limit, usage = root / "memory", "memory.limit_in_bytes", "memory.usage_in_bytes"
        else:
            continue
        rooms += _rooms_up(base, rel.strip("/"), limit, usage)
    return min(rooms) if rooms else None


def _rooms_up(base: Path, rel: str, limit: str, usage: str) -> list:
    """Limit - usage of the cgroup and each ancestor (inside a container only the visible part exists)."""
    out, parts = [], [p for p in rel.split("/") if p]
    for k in range(len(parts), -1, -1):
        folder = base.joinpath(*parts[:k])
        cap = _read_int(folder / limit)
        if cap is not None:
            out.append(cap - (_read_int(folder / usage) or 0))
    return out
