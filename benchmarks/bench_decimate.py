"""Decimation fidelity and speed (issue 14), with floors measured in the same run.

1. Fidelity: the 327,680-triangle bumpy sphere of bench_bake (r = 1 + 0.01 sin 12x sin 12y sin 12z)
   decimated to 5,000 triangles with each decimator. Distances are upper bounds measured with
   Embree both ways: a sample of one surface is compared with the point of the other met by the
   ray through it toward the centre (that point is on the other surface, so the true distance is
   no larger). 400k samples a side; printed as % of the bounding-box diagonal. Also the topology.
2. Speed: a 5,242,880-triangle sphere decimated to 20,000 with ``fast``, against two floors in
   the same run: fast-simplification called on the same arrays alone, and building the edge
   adjacency of the input (sorting its half-edges), the least any topology-aware step costs.
3. Whole process: ``meshbake bake HIGH -o OUT --decimate 5000`` on the 327k case at 1024^2,
   against ``meshbake bake HIGH LOW`` with the low that run wrote (same low, no decimation or
   unwrap): the ratio the issue bounds by 2.

    nice -n 10 python benchmarks/bench_decimate.py [--skip-big] [--skip-process]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

import meshbake
from meshbake.baking.raycast import HighScene
from meshbake.mesh.topology import describe


def bumpy_sphere(subdivisions=7):
    ico = trimesh.creation.icosphere(subdivisions=subdivisions)
    v = np.asarray(ico.vertices)
    bump = 1.0 + 0.01 * np.sin(12 * v[:, 0]) * np.sin(12 * v[:, 1]) * np.sin(12 * v[:, 2])
    return trimesh.Trimesh(v * bump[:, None], ico.faces, process=False)


def radial_gaps(points, other: HighScene):
    """| |p| - radius of ``other`` along p's direction |: >= the distance from p to ``other``."""
    r = np.linalg.norm(points, axis=1)
    u = points / r[:, None]
    hits = other.intersect(3 * u, -u, np.full(len(u), 3.0), keep_backfaces=True)
    assert (hits.face >= 0).all(), "a ray missed: the surface is not star-shaped around the centre"
    return np.abs(r - (3.0 - hits.t))


def fidelity(high, high_scene, low, n=400_000):
    diagonal = np.linalg.norm(np.ptp(high.vertices, axis=0))
    p_low, _ = trimesh.sample.sample_surface(low, n, seed=1)
    p_high, _ = trimesh.sample.sample_surface(high, n, seed=2)
    a = radial_gaps(p_low, high_scene)
    b = radial_gaps(p_high, HighScene.from_mesh(low))
    return 100 * max(a.max(), b.max()) / diagonal, 100 * np.concatenate([a, b]).mean() / diagonal


def part_fidelity():
    high = bumpy_sphere(7)
    scene = HighScene.from_mesh(high)
    print(f"1. fidelity: bumpy sphere, {len(high.faces):,} -> 5,000 triangles "
          f"(input: {describe(high.faces).summary()})")
    for decimator in ("fast", "meshlab"):
        try:
            t0 = time.perf_counter()
            low = meshbake.decimate(high, faces=5000, decimator=decimator)
            seconds = time.perf_counter() - t0
        except meshbake.MeshbakeError as exc:
            print(f"   {decimator:8s} skipped: {exc}")
            continue
        hausdorff, mean = fidelity(high, scene, low)
        d = low.metadata["decimate"]
        print(f"   {decimator:8s} {d['faces_out']:,} triangles in {seconds:.2f} s: Hausdorff <= {hausdorff:.3f}% "
              f"of the diagonal (target 0.5%), mean <= {mean:.4f}% (target 0.1%); {d['topology_out']}")


def part_speed():
    import fast_simplification

    ico = trimesh.creation.icosphere(subdivisions=9)
    vertices, faces = np.asarray(ico.vertices), np.asarray(ico.faces, dtype=np.int64)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    t0 = time.perf_counter()
    a, b = faces.reshape(-1), faces[:, [1, 2, 0]].reshape(-1)
    np.argsort(np.minimum(a, b) * len(vertices) + np.maximum(a, b))
    adjacency = time.perf_counter() - t0
    t0 = time.perf_counter()
    fast_simplification.simplify(vertices, faces, target_count=20000)
    raw = time.perf_counter() - t0
    t0 = time.perf_counter()
    low = meshbake.decimate(mesh, faces=20000)
    ours = time.perf_counter() - t0
    print(f"2. speed: {len(faces):,} -> {len(low.faces):,} triangles with fast: {ours:.2f} s (target < 15 s); "
          f"fast-simplification alone {raw:.2f} s (x{ours / raw:.2f}); edge adjacency floor {adjacency:.2f} s "
          f"(x{ours / adjacency:.1f})")


def _run(*args) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "meshbake_cli.main", *map(str, args), "-q"], check=True)
    return time.perf_counter() - t0


def part_process():
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        high_path = tmp / "bumpy_high.ply"
        bumpy_sphere(7).export(high_path)
        auto = _run("bake", high_path, "-o", tmp / "auto", "--decimate", "5000", "--size", "1024")
        given = _run("bake", high_path, tmp / "auto" / "bumpy_low.obj", "-o", tmp / "given", "--size", "1024")
        rep = json.loads((tmp / "auto" / "bumpy_report.json").read_text())
        t = rep["timings_s"]
        print(f"3. process, 1024^2: bake --decimate 5000 {auto:.2f} s, bake with that low given {given:.2f} s: "
              f"x{auto / given:.2f} (target < 2); hit {100 * rep['hit_fraction']:.3f}% (target >= 99.9%); "
              f"decimate {t.get('decimate', 0):.2f} s, unwrap {t.get('unwrap', 0):.2f} s inside")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--skip-big", action="store_true", help="skip the 5M-triangle speed case")
    ap.add_argument("--skip-process", action="store_true", help="skip the whole-process bake comparison")
    args = ap.parse_args()
    part_fidelity()
    if not args.skip_big:
        part_speed()
    if not args.skip_process:
        part_process()


if __name__ == "__main__":
    main()
