"""Start-up: ``meshbake --help`` and ``meshbake bake --help``, and a batch rerun of up-to-date assets.

Case (issue 18): best of ``--repeat`` wall times of a fresh ``python -m meshbake_cli.main --help`` and
``... bake --help``, against ``python -c pass`` (the interpreter's own floor; the ratio says what
meshbake adds). Then ``--assets`` tiny assets (a 2-triangle high over a 2-triangle low with UVs, in
10 folders) are baked once at ``--size 8`` and the batch is run again: every asset is up to date, so
the rerun only plans (hashes the inputs, reads the state) and skips. Its time beyond start-up is the
rerun's wall time minus ``bake --help``'s (both best of ``--repeat``). Targets: 0.3 s for each
``--help`` and 1 s beyond start-up for the rerun of 100 assets.

    python benchmarks/bench_start.py [--repeat 5] [--assets 100]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CLI = [sys.executable, "-m", "meshbake_cli.main"]

HIGH = "v 0 0 0.01\nv 1 0 0.01\nv 1 1 0.01\nv 0 1 0.01\nf 1 2 3\nf 1 3 4\n"
LOW = ("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
       "f 1/1 2/2 3/3\nf 1/1 3/3 4/4\n")


def best(cmd, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        times.append(time.perf_counter() - t0)
        if proc.returncode != 0:
            sys.exit(f"{' '.join(cmd[2:])} failed ({proc.returncode}): {proc.stderr.strip()}")
    return min(times)


def make_assets(root: Path, n: int) -> None:
    for i in range(n):
        d = root / f"set{i % 10}"
        d.mkdir(parents=True, exist_ok=True)
        (d / f"prop{i}_high.obj").write_text(HIGH)
        (d / f"prop{i}_low.obj").write_text(LOW)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--assets", type=int, default=100)
    args = ap.parse_args()

    floor = best([sys.executable, "-c", "pass"], args.repeat)
    top = best([*CLI, "--help"], args.repeat)
    bake = best([*CLI, "bake", "--help"], args.repeat)
    print(f"python -c pass        {floor:6.3f} s")
    print(f"meshbake --help       {top:6.3f} s  ({top / floor:.1f}x the floor; target 0.3 s)")
    print(f"meshbake bake --help  {bake:6.3f} s  ({bake / floor:.1f}x the floor; target 0.3 s)")

    with tempfile.TemporaryDirectory() as tmp:
        assets, out = Path(tmp) / "assets", Path(tmp) / "out"
        make_assets(assets, args.assets)
        batch = [*CLI, "batch", str(assets), "-o", str(out), "-q", "--size", "8", "--maps", "normal"]
        t0 = time.perf_counter()
        first = subprocess.run(batch, capture_output=True, text=True)
        if first.returncode != 0:
            sys.exit(f"first batch failed ({first.returncode}): {first.stderr.strip()}")
        print(f"first batch           {time.perf_counter() - t0:6.3f} s  ({args.assets} assets baked at 8x8)")
        rerun = best(batch, args.repeat)
        print(f"batch rerun           {rerun:6.3f} s  ({args.assets} assets up to date)")
        print(f"  beyond start-up     {rerun - bake:6.3f} s  (rerun - bake --help; target 1 s)")


if __name__ == "__main__":
    main()
