"""A batch of 200 small assets: the report page opens in headless Chromium in under 2 s (issue 23).

Case: one small asset (a bumpy sphere, 5,120 faces, onto an icosphere of 320 faces, 64^2) is baked once
and its outputs copied into 200 asset folders under OUT, with a batch_report.json listing them (a few
failed, a few flagged by QA), as ``meshbake batch`` writes it. ``meshbake.report(OUT)`` is timed, then
Chromium (SwiftShader, network disabled) opens ``OUT/index.html`` with ``--dump-dom``: the page's load
time is its wall time minus the same browser's time for an empty page, median of ``--repeat`` runs.
Checked: the table has 200 rows, the page references no GLB script (thumbnails only: an asset's GLB is
loaded only by its own page) and logs no JavaScript error. Target: page load < 2 s.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

import meshbake

CHROMIUM = ["--headless", "--no-sandbox", "--disable-gpu", "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
            "--host-resolver-rules=MAP * ~NOTFOUND", "--proxy-server=127.0.0.1:9", "--disable-background-networking",
            "--no-first-run", "--enable-logging=stderr", "--v=0", "--dump-dom"]


def asset(folder: Path) -> Path:
    s = trimesh.creation.icosphere(subdivisions=4)
    d = np.asarray(s.vertices)
    r = 1 + 0.05 * np.sin(5 * d[:, 0]) * np.sin(5 * d[:, 1] + 1)
    trimesh.Trimesh(d * r[:, None], s.faces, process=False).export(folder / "one_high.ply")
    ico = trimesh.creation.icosphere(subdivisions=2)
    trimesh.Trimesh(ico.vertices, ico.faces, process=False).export(folder / "one_low.obj")
    out = folder / "one"
    meshbake.bake(str(folder / "one_high.ply"), str(folder / "one_low.obj"), size=64, samples=1,
                  maps="normal,height").save(out, "one")
    return out


def batch(root: Path, n: int) -> Path:
    src = asset(root)
    out = root / "out"
    entries = []
    for i in range(n):
        name, folder = f"a{i:03d}", f"g{i // 50}"
        status = "failed" if i % 37 == 5 else "baked"
        e = {"id": f"{folder}/{name}", "folder": folder, "name": name, "status": status, "reason": "new",
             "high": "one_high.ply", "outputs": [], "wall_s": 0.5 + i % 7 * 0.1, "hit_fraction": 1.0,
             "warnings": [], "qa": {"misses_pct": 1.0 if i % 11 == 3 else 0.0, "near_limit_pct": 0.0}}
        if status == "baked":
            dest = out / folder
            dest.mkdir(parents=True, exist_ok=True)
            for f in src.iterdir():
                shutil.copyfile(f, dest / f.name.replace("one", name, 1))
            rep = json.loads((dest / f"{name}_report.json").read_text())
            rep["glb"] = f"{name}.glb"
            for m in rep["maps"].values():
                m["file"] = m["file"].replace("one", name, 1)
            (dest / f"{name}_report.json").write_text(json.dumps(rep))
            e["outputs"] = [f"{folder}/{name}_report.json", f"{folder}/{name}.glb"]
        else:
            e["reason"] = "no ray hit the high mesh"
        entries.append(e)
    counts = {"total": n, "baked": sum(e["status"] == "baked" for e in entries),
              "failed": sum(e["status"] == "failed" for e in entries), "skipped": 0, "unpaired": 0}
    (out / "batch_report.json").write_text(json.dumps(
        {"assets_root": str(root), "out": str(out), "executor": "local", "workers": 1, "timings_s": {"total": 1.0},
         "counts": counts, "assets": entries, "warnings": []}))
    return out


def browse(chromium: str, url: str) -> tuple:
    t0 = time.perf_counter()
    proc = subprocess.run([chromium, *CHROMIUM, url], capture_output=True, text=True, timeout=120)
    return time.perf_counter() - t0, proc


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--assets", type=int, default=200)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    with tempfile.TemporaryDirectory() as tmp:
        out = batch(Path(tmp), args.assets)
        t0 = time.perf_counter()
        index = meshbake.report(out)
        print(f"meshbake.report: {args.assets} assets in {time.perf_counter() - t0:.2f} s")
        html = index.read_text() + (out / "index_data.js").read_text()
        assert "_report_glb.js" not in html and ".glb" not in re.sub(r'"outputs".*?]', "", html)
        if chromium is None:
            print("no chromium: page load not measured")
            return 0
        blank = Path(tmp) / "blank.html"
        blank.write_text("<!doctype html><title>x</title>")
        loads = []
        for _ in range(args.repeat):
            base, _ = browse(chromium, blank.as_uri())
            wall, proc = browse(chromium, index.as_uri())
            rows = len(re.findall(r"<tr data-id=", proc.stdout))
            errors = [l for l in proc.stderr.splitlines() if "CONSOLE" in l and ("JSERROR" in l or "Uncaught" in l)]
            assert rows == args.assets and not errors, (rows, errors)
            loads.append(wall - base)
            print(f"  page {wall:.2f} s, empty page {base:.2f} s: load {wall - base:.2f} s, {rows} rows")
        load = statistics.median(loads)
        print(f"report page load (median): {load:.2f} s (target < 2 s): {'OK' if load < 2 else 'SLOW'}")
        return 0 if load < 2 else 1


if __name__ == "__main__":
    sys.exit(main())
