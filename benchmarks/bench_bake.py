"""Bake speed against a floor measured in the same run: the same rays cast straight through embreex.

Case (issue 2): a 327,680-triangle bumpy sphere (high) onto a 1,280-triangle icosphere (low,
unwrapped once before timing) at 1024^2 with 4 samples, and with 1 sample. Prints wall times,
rays/s and two ratios: the one-shot bake against building the same Embree scene and casting
the same rays (``ratio_vs_floor``), and a bake with a prepared high (``prepare_high``, the BVH
already built) against the cast alone (``ratio_prepared_vs_cast_only``). ``--big`` adds the
peak memory of a 4096^2 bake with 4 samples (in a child process, so its peak is its own), and
each line the whole ``meshbake bake`` process time.

    python benchmarks/bench_bake.py [--size 1024] [--big]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import trimesh

import meshbake
from meshbake.baking.raycast import HighScene
from meshbake.baking.rays import RaySetup, auto_ray_distance
from meshbake.core.threads import default_threads
from meshbake.mesh.normals import ray_normals
from meshbake.mesh.raster import UVRasteriser


def make_case():
    ico = trimesh.creation.icosphere(subdivisions=7)
    v = ico.vertices
    bump = 1.0 + 0.01 * np.sin(12 * v[:, 0]) * np.sin(12 * v[:, 1]) * np.sin(12 * v[:, 2])
    high = trimesh.Trimesh(v * bump[:, None], ico.faces, process=False)
    low = trimesh.Trimesh(trimesh.creation.icosphere(subdivisions=3).vertices,
                          trimesh.creation.icosphere(subdivisions=3).faces, process=False)
    low = meshbake.unwrap(meshbake.load_mesh(low), size=(1024, 1024))
    return meshbake.load_mesh(high, "high"), low


def bake_rays(high, low, size, samples):
    """The primary rays the bake casts, built outside any timing."""
    scene = HighScene.from_mesh(high)
    normals = ray_normals(low)
    d, _ = auto_ray_distance(scene, low, normals)
    rec = UVRasteriser(low.visual.uv, low.faces, size, size, samples).band(0, size)
    a = RaySetup(low, normals, d).rays(rec.face, rec.bary)
    as32 = lambda x: np.ascontiguousarray(x, dtype=np.float32)
    return as32(a["origin"].T), as32(a["direction"].T), as32(a["tmax"])


def floor(high, origins, directions, tmax, threads):
    """Build the Embree scene and cast the rays on all cores, with embreex alone."""
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    t0 = time.perf_counter()
    scene = rtcore_scene.EmbreeScene(robust=True)
    TriangleMesh(scene, high.vertices.astype(np.float32), high.faces.astype(np.int32))
    scene.run(origins[:1], directions[:1], dists=tmax[:1].copy())  # commit
    t1 = time.perf_counter()
    chunk = 1 << 15

    def cast(s):
        sl = slice(s, s + chunk)
        return scene.run(origins[sl], directions[sl], dists=tmax[sl].copy(), output=True)

    with ThreadPoolExecutor(threads) as pool:
        list(pool.map(cast, range(0, len(origins), chunk)))
    t2 = time.perf_counter()
    return t1 - t0, t2 - t1


def peak_memory_4096():
    code = ("import resource, meshbake, sys; sys.path.insert(0, 'benchmarks'); from bench_bake import make_case;"
            "h, l = make_case(); r = meshbake.bake(h, l, size=4096, samples=4);"
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def whole_process(high, low, samples):
    """Wall time of ``meshbake bake`` as a whole process (start-up, load, bake, write)."""
    import tempfile
    from pathlib import Path

    from meshbake.io.export import write_mesh

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        high.export(tmp / "case_high.ply")
        write_mesh(tmp / "case_low.obj", low)
        cmd = [sys.executable, "-m", "meshbake_cli.main", "bake", str(tmp / "case_high.ply"),
               str(tmp / "case_low.obj"), "-o", str(tmp / "out"), "--samples", str(samples), "--quiet"]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True)
        return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--big", action="store_true", help="also measure the 4096^2 peak memory")
    args = ap.parse_args()
    threads = default_threads()
    high, low = make_case()
    print(f"high {len(high.faces)} triangles, low {len(low.faces)} triangles, {threads} threads")
    for samples in (4, 1):
        o, d, t = bake_rays(high, low, args.size, samples)
        build, cast = floor(high, o, d, t, threads)
        t0 = time.perf_counter()
        result = meshbake.bake(high, low, size=args.size, samples=samples)
        bake_s = time.perf_counter() - t0
        rays = result.report["rays"]
        floor_s = build + cast
        prepared = meshbake.prepare_high(high)
        t0 = time.perf_counter()
        meshbake.bake(prepared, low, size=args.size, samples=samples)
        prepared_s = time.perf_counter() - t0
        print(json.dumps({
            "samples": samples, "rays": rays, "bake_s": round(bake_s, 3),
            "floor_build_s": round(build, 3), "floor_cast_s": round(cast, 3),
            "bake_rays_per_s": round(rays / bake_s), "floor_rays_per_s": round(len(o) / cast),
            "ratio_vs_floor": round(bake_s / floor_s, 3),
            "bake_prepared_high_s": round(prepared_s, 3),
            "ratio_prepared_vs_cast_only": round(prepared_s / cast, 3),
            "whole_process_s": round(whole_process(high, low, samples), 3),
            "stages_s": result.report["timings_s"],
        }))
    if args.big:
        print(json.dumps({"bake_4096_samples4_peak_MB": round(peak_memory_4096())}))


if __name__ == "__main__":
    main()
