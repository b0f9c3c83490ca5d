"""Memory a bake needs, checked before any work starts.

Contract
- ``estimate_bytes(settings, high_triangles)``: peak bytes of a bake (its maps'
  buffers per texel, the high and its Embree scene per triangle, a fixed base).
- ``high_triangles(high)``: counted when loaded, bounded from the file size when not.
- ``check_memory(settings, high)``: ``UsageError`` with the estimate when it is
  more than 90% of ``meshbake.core.memory.available_bytes()`` (which honours
  ``ulimit -v`` and cgroup limits).
"""

from __future__ import annotations

from meshbake.core import memory
from meshbake.core.errors import UsageError
from meshbake.maps import MAPS

from .raycast import HighScene


def estimate_bytes(settings, high_triangles: int = 0) -> int:
    """Peak memory of a bake: its maps (measured: ~1.6 GB at 4096^2 with two normal maps) plus
    the high mesh and its Embree scene (measured: ~260 bytes per triangle at 5.2M triangles)."""
    width, height = settings.size
    per_texel = 40 + sum(MAPS[m].bytes_per_texel for m in settings.maps)
    return width * height * per_texel + HIGH_BYTES_PER_TRIANGLE * high_triangles + (300 << 20)


HIGH_BYTES_PER_TRIANGLE = 260
# File bytes per triangle, per format, to count a high's triangles from its size before reading
# it: a binary PLY face row plus half a float32 vertex (19), STL's 50-byte records; for OBJ, 60
# is between a sculpt with positions only (~41: "f a b c" plus half a "v" line, 7-digit indices)
# and one with normals (~82) or UVs too (~110).
_FILE_BYTES_PER_TRIANGLE = {".obj": 60, ".ply": 19, ".stl": 50, ".off": 40}


def high_triangles(high) -> int:
    """Triangles of ``high`` for the estimate: counted when loaded, bounded by its file's size when not."""
    import os
    from pathlib import Path

    if isinstance(high, HighScene):
        return 0  # already in memory
    if hasattr(high, "faces"):
        return len(high.faces)
    try:
        path = Path(os.fspath(high))
        return path.stat().st_size // _FILE_BYTES_PER_TRIANGLE.get(path.suffix.lower(), 40)
    except (OSError, TypeError):
        return 0  # a missing file is reported by the loader


def check_memory(settings, high=None):
    need, have = estimate_bytes(settings, high_triangles(high)), memory.available_bytes()
    if need > 0.9 * have:
        w, h = settings.size
        raise UsageError(f"a {w}x{h} bake of {', '.join(settings.maps)} needs about {need / 2**30:.1f} GiB, "
                         f"more than the {have / 2**30:.1f} GiB available; use a smaller --size or fewer maps")
