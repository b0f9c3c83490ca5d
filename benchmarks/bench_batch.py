"""``meshbake batch`` on 8 small assets: --jobs 2 against --jobs 1 (whole command, as a farm runs it).

Case (issue 5): 8 assets in two folders, each a bumpy plate (high, ~28k triangles) onto a flat
plate with UVs (low), 256^2 maps (normal, object-space normal, height), 4 samples. Every run is
``--force`` into the same OUT, so each bakes all 8; best of ``--repeat`` wall times per setting.
With --jobs 1 each bake gets all cores as threads; with --jobs N each of N processes gets
cores / N. Prints the wall times, the in-process batch time from batch_report.json, the mean
per-asset bake time, and the speed-up.

    python benchmarks/bench_batch.py [--assets 8] [--size 256] [--repeat 3] [--jobs 2]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from analytic import flat_grid, heightfield_mesh  # noqa: E402

from meshbake.core.threads import default_threads


def make_assets(root: Path, n: int) -> None:
    high, low = heightfield_mesh(120), flat_grid(4)
    for i in range(n):
        d = root / f"set{i % 2}"
        d.mkdir(parents=True, exist_ok=True)
        high.export(d / f"prop{i}_high.ply")
        low.export(d / f"prop{i}_low.obj")


def run_batch(assets: Path, out: Path, jobs: int, size: int) -> tuple[float, dict]:
    cmd = [sys.executable, "-m", "meshbake_cli.main", "batch", str(assets), "-o", str(out), "--force", "-q",
           "--jobs", str(jobs), "--size", str(size), "--maps", "normal,object-normal,height"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        sys.exit(f"batch failed ({proc.returncode}): {proc.stderr.strip()}")
    return wall, json.loads((out / "batch_report.json").read_text())


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--assets", type=int, default=8)
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--jobs", type=int, default=2, help="the parallel setting compared with --jobs 1")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        assets, out = Path(tmp) / "assets", Path(tmp) / "out"
        make_assets(assets, args.assets)
        run_batch(assets, out, 1, args.size)  # warm-up: file cache, .pyc
        results = {}
        for jobs in (1, args.jobs):
            runs = [run_batch(assets, out, jobs, args.size) for _ in range(args.repeat)]
            wall, rep = min(runs, key=lambda r: r[0])
            bake = [a["timings_s"]["total"] for a in rep["assets"] if a["status"] == "baked"]
            results[jobs] = wall
            print(f"--jobs {jobs}: {wall:6.2f} s wall (batch {rep['timings_s']['total']:.2f} s in-process), "
                  f"{len(bake)} assets, mean bake {sum(bake) / len(bake):.3f} s each, "
                  f"{max(1, default_threads() // jobs)} threads per bake")
    print(f"speed-up --jobs {args.jobs} vs --jobs 1: {results[1] / results[args.jobs]:.2f}x "
          f"on {default_threads()} cores ({args.assets} assets, {args.size}^2)")


if __name__ == "__main__":
    main()
