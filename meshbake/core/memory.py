"""How much memory this process may still use, for refusing work that cannot fit before it starts.

Contract
- ``available_bytes()`` is the smallest of: the machine's available memory
  (``MemAvailable``), the room left under the process's address-space limit
  (``RLIMIT_AS``, as ``ulimit -v`` sets it), and the room left under the
  memory limit of every cgroup the process is in (v2 ``memory.max``, v1
  ``memory.limit_in_bytes``: the container limit of a build farm).
- Unknown or unlimited sources are skipped; 8 GiB when nothing is known.
- ``keep_freed_memory()``: with glibc, freed memory stays in the process
  for the next allocation instead of going back to the system: arrays up
  to 32 MiB come from the heap (``M_MMAP_THRESHOLD``), which keeps 256 MiB
  of free memory before trimming (``M_TRIM_THRESHOLD``) and grows by 64
  MiB at a time (``M_TOP_PAD``). The per-sample stages allocate and free
  megabytes of numpy temporaries per band; fresh pages from the system are
  page faults, which made repeated bakes in one process (a pipeline, a
  benchmark) about a quarter slower on a virtual machine. It changes
  nothing but speed and how much memory the process holds (up to the trim
  threshold above what it uses). Called once per process, at the end of
  :func:`meshbake.bake`: a one-shot bake (the command line) keeps glibc's
  defaults and its peak memory (measured: the first bake gains no time
  and its peak grew 15-20 %); ``MESHBAKE_KEEP_MEMORY=0`` leaves the
  allocator alone; a no-op without glibc.
"""

from __future__ import annotations

import os
from pathlib import Path

_UNLIMITED = 1 << 60
_MMAP, _TRIM, _TOP_PAD = 32 << 20, 256 << 20, 64 << 20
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
    # M_MMAP_THRESHOLD (-3): arrays up to 32 MiB (glibc's largest) come from the heap, not from fresh
    # mappings; M_TRIM_THRESHOLD (-1) and M_TOP_PAD (-2): freed heap stays for the next ones. The first
    # matters on the main thread, the pad on the band threads' own heaps (measured: 50x fewer page faults).
    _kept[0] = all(mallopt(option, value) for option, value in ((-3, _MMAP), (-1, _TRIM), (-2, _TOP_PAD)))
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
