"""Issue 20's hard-surface case (tests/hard_surface_case.py) at 1024^2, 4 samples: the figures of
--skew auto, --ray-normals averaged (skew off), mesh (skew off) and --cage auto, and the time of
--skew auto and --cage auto against the plain bake (skew off, no cage; target <= +10 %).

    PYTHONPATH=. python benchmarks/bench_hard_surface.py [SIZE] [REPEATS]
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

import hard_surface_case as hs  # noqa: E402

import meshbake  # noqa: E402

CASES = {
    "skew auto": dict(skew="auto"),
    "averaged (skew off)": dict(skew="off", ray_normals="averaged"),
    "mesh (skew off)": dict(skew="off", ray_normals="mesh"),
    "cage auto": dict(skew="off", cage="auto"),
}


def main(size=1024, repeats=3):
    high, low = hs.high_mesh(), hs.low_box()
    scene = meshbake.prepare_high(high)  # the scene built once: the times compare the bakes themselves
    common = dict(size=size, samples=4, maps=["object_normal", "height"], padding=4)
    times = {}
    for name, kw in CASES.items():
        best, result = float("inf"), None
        for _ in range(repeats):
            t = time.perf_counter()
            result = meshbake.bake(scene, low, **common, **kw)
            best = min(best, time.perf_counter() - t)
        times[name] = best
        m = hs.measure(result, size)
        worst = max(m["details"], key=lambda d: d["offset_texels"])
        print(f"{name:22s} detail offset max {worst['offset_texels']:.3f} texel, IoU min "
              f"{min(d['iou'] for d in m['details']):.3f}, edge p90 {m['edge_p90_deg']:.2f} deg, misses "
              f"{m['misses']}, flat p99 {m['flat_p99_deg']:.3f} deg, ray distance {result.report['ray_distance']:.4f} "
              f"({result.report['ray_distance_source']}), {best:.2f} s")
    plain = times["averaged (skew off)"]
    print(json.dumps({"skew_auto_overhead": times["skew auto"] / plain - 1,
                      "cage_auto_overhead": times["cage auto"] / plain - 1}))


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:3]))
