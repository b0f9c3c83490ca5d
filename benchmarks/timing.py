"""What the benchmarks share: the best wall time of a few runs (imported by its siblings, not a benchmark)."""

from __future__ import annotations

import time


def best(fn, repeat: int = 5) -> float:
    """The least wall time of ``repeat`` calls of ``fn()``: the run least disturbed by the machine."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)
