"""What the benchmarks share: the best wall time of a few runs, and the median cost of an addition measured in
interleaved pairs (imported by its siblings, not a benchmark)."""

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


def added_cost(base, more, pairs: int = 6) -> dict:
    """The wall and CPU seconds ``more()`` adds to ``base()``: the median over ``pairs`` interleaved pairs of
    runs (a drift of the machine's speed hits both sides of a pair alike), with ``base``'s medians."""
    import statistics

    def run(fn):
        w, c = time.perf_counter(), time.process_time()
        fn()
        return time.perf_counter() - w, time.process_time() - c

    base(), more()  # warm-up
    a, b = zip(*[(run(base), run(more)) for _ in range(pairs)])
    med = statistics.median
    return {"base_wall": med(x[0] for x in a), "base_cpu": med(x[1] for x in a),
            "added_wall": med(y[0] - x[0] for x, y in zip(a, b)), "added_cpu": med(y[1] - x[1] for x, y in zip(a, b))}
