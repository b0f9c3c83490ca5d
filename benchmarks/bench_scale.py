"""Production-size bakes (issue 11) against a floor measured in the same run.

Cases: a bumpy sphere high of 5.2M or 21M triangles (OBJ with normals, and binary PLY; generated
once into ~/.cache/meshbake-bench by scale_case.py) onto a 5,120-face icosphere without UVs,
tangent-space map only, at 4096^2 and/or 8192^2. Each bake is a whole ``meshbake bake``
process; it prints the wall time, the report's per-stage timings_s, the process's peak memory,
and the ratio against the floor: reading the file's bytes + building the Embree scene + casting
the same primary rays straight through embreex on all cores (what no loader or baker can beat).
``--blender S`` adds the ratio against a Blender whole-process time measured elsewhere (37.2 s
for the 5.2M OBJ at 4096^2, 1 sample, on this machine: import 8.5 s + bake 26 s);
``--blender-python PY`` runs Blender (``PY`` has ``bpy``; not a project dependency) on the same
files in the same run, through ``blender_bake.py``, and uses its whole-process time.
``--pad`` compares the padding plan with scipy's dense chessboard transform at 8192^2.

    nice -n 10 python benchmarks/bench_scale.py --high 5M --format obj --size 4096 --samples 1
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from scale_case import SUBDIVISIONS, case_files, low_file  # noqa: E402

_PEAK = ("import resource, subprocess, sys; r = subprocess.run(sys.argv[1:]); "
         "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss); sys.exit(r.returncode)")


def whole_process(high: Path, low: Path, size: int, samples: int, maps: str):
    """(wall s, peak MB, report) of one ``meshbake bake`` process."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "meshbake_cli.main", "bake", str(high), str(low), "-o", tmp,
               "--size", str(size), "--samples", str(samples), "--maps", maps, "--quiet"]
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, "-c", _PEAK, *cmd], capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if out.returncode:
            raise SystemExit(out.stderr)
        report = json.loads(next(Path(tmp).glob("*_report.json")).read_text())
    return wall, int(out.stdout.split()[-1]) / 1024, report


def primary_rays(size: int, samples: int, ray_distance: float):
    """The bake's primary rays (same low unwrap, same ray distance), built outside any timing."""
    import meshbake
    from meshbake.baking.rays import RaySetup
    from meshbake.mesh.normals import ray_normals
    from meshbake.mesh.raster import UVRasteriser

    low = meshbake.unwrap(meshbake.load_mesh(low_file(), "low"), size=(size, size), padding=16)
    normals = ray_normals(low)
    rec = UVRasteriser(low.visual.uv, low.faces, size, size, samples).band(0, size)
    a = RaySetup(low, normals, ray_distance).rays(rec.face, rec.bary)
    as32 = lambda x: np.ascontiguousarray(x, dtype=np.float32)  # noqa: E731
    return as32(a["origin"].T), as32(a["direction"].T), as32(a["tmax"])


def floor(path: Path, vertices, faces, rays, threads: int) -> dict:
    """Read the file's bytes, build the Embree scene, cast the rays: embreex alone."""
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    origins, directions, tmax = rays
    t0 = time.perf_counter()
    with open(path, "rb") as fh:
        while fh.read(1 << 24):
            pass
    t1 = time.perf_counter()
    scene = rtcore_scene.EmbreeScene(robust=True)
    TriangleMesh(scene, vertices, faces)
    scene.run(origins[:1], directions[:1], dists=tmax[:1].copy())  # commit: build the BVH
    t2 = time.perf_counter()
    chunk = 1 << 15

    def cast(s):
        sl = slice(s, s + chunk)
        scene.run(origins[sl], directions[sl], dists=tmax[sl].copy(), output=True)

    with ThreadPoolExecutor(threads) as pool:
        list(pool.map(cast, range(0, len(origins), chunk)))
    t3 = time.perf_counter()
    return {"read_bytes_s": round(t1 - t0, 3), "scene_s": round(t2 - t1, 3), "cast_s": round(t3 - t2, 3),
            "total_s": round(t3 - t0, 3)}


def bench_case(high: Path, args, threads: int):
    from meshbake.io.load import load_mesh

    if not args.no_floor:
        mesh = load_mesh(high, "high")  # outside the timings: arrays for the floor's scene
        vertices = np.asarray(mesh.vertices, dtype=np.float32)
        faces = np.asarray(mesh.faces, dtype=np.int32)
        del mesh
    for size in args.size:
        wall, peak, report = whole_process(high, low_file(), size, args.samples, args.maps)
        line = {"high": high.name, "triangles": report["high"]["faces"],
                "file_MB": round(high.stat().st_size / 1e6), "size": size, "samples": args.samples, "maps": args.maps, "whole_process_s": round(wall, 2),
                "peak_MB": round(peak), "stages_s": report["timings_s"], "rays": report["rays"],
                "load_MB_per_s": round(high.stat().st_size / 1e6 / report["timings_s"]["load"])}
        if not args.no_floor:
            fl = floor(high, vertices, faces, primary_rays(size, args.samples, report["ray_distance"]), threads)
            line.update(floor=fl, ratio_vs_floor=round(wall / fl["total_s"], 2))
        if args.blender_python:
            blender = blender_side(args.blender_python, high, size, args.samples)
            line["blender"] = blender
            line["ratio_vs_blender"] = round(wall / blender["whole_process_s"], 2)
        elif args.blender:
            line["ratio_vs_blender"] = round(wall / args.blender, 2)
        print(json.dumps(line), flush=True)


def blender_side(python: str, high: Path, size: int, samples: int) -> dict:
    """Blender's import + Cycles bake of the same files, as a whole process, with its peak memory."""
    script = Path(__file__).resolve().parent / "blender_bake.py"
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", _PEAK, python, str(script), str(high), str(low_file()),
                          str(size), str(samples)], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if out.returncode:
        raise SystemExit(out.stderr[-2000:])
    lines = out.stdout.strip().splitlines()
    result = json.loads(next(line for line in lines if line.startswith("{")))
    result.update(whole_process_s=round(wall, 2), peak_MB=round(int(lines[-1]) / 1024))
    return result


def bench_pad(size: int = 8192):
    """The padding plan against scipy's dense chessboard transform with indices."""
    import meshbake
    from meshbake.baking.pad import nearest_valid, padding_plan
    from meshbake.mesh.raster import UVRasteriser

    low = meshbake.unwrap(meshbake.load_mesh(low_file(), "low"), size=(size, size))
    rec = UVRasteriser(low.visual.uv, low.faces, size, size, 1).band(0, size)
    valid = np.zeros(size * size, dtype=bool)
    valid[rec.texel] = True
    valid = valid.reshape(size, size)
    t0 = time.perf_counter()
    plan = padding_plan(valid, 16)
    t1 = time.perf_counter()
    dist, rows, cols = nearest_valid(valid)
    target = ~valid & (dist <= 16)
    t2 = time.perf_counter()
    assert np.array_equal(plan[2], valid | target)
    print(json.dumps({"pad_size": size, "chart_coverage": round(float(valid.mean()), 3),
                      "filled": int(target.sum()), "plan_s": round(t1 - t0, 3),
                      "scipy_cdt_with_indices_s": round(t2 - t1, 3), "ratio": round((t1 - t0) / (t2 - t1), 3)}))


def main():
    from meshbake.core.threads import default_threads

    ap = argparse.ArgumentParser()
    ap.add_argument("--high", nargs="+", default=["5M"], choices=sorted(SUBDIVISIONS))
    ap.add_argument("--format", nargs="+", default=["obj", "ply"], choices=["obj", "ply"])
    ap.add_argument("--size", nargs="+", type=int, default=[4096])
    ap.add_argument("--samples", type=int, default=1)
    ap.add_argument("--maps", default="normal")
    ap.add_argument("--blender", type=float, default=None, help="Blender's whole-process seconds, for a ratio")
    ap.add_argument("--blender-python", default=None, help="a Python with bpy: run Blender side by side")
    ap.add_argument("--no-floor", action="store_true", help="whole process only (peak memory runs)")
    ap.add_argument("--pad", action="store_true", help="only compare the padding plan with scipy's")
    args = ap.parse_args()
    if args.pad:
        bench_pad()
        return
    threads = default_threads()
    for name in args.high:
        obj, ply = case_files(SUBDIVISIONS[name])
        for fmt in args.format:
            bench_case(obj if fmt == "obj" else ply, args, threads)


if __name__ == "__main__":
    main()
