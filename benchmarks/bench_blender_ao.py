"""AO side by side with Blender 5.0.1 (issue 22): speed on the bumpy sphere, accuracy there and on the wall.

Case: the 327,680-triangle bumpy sphere of ``bench_bake.py`` onto its 1,280-triangle icosphere (unwrapped
once by meshbake; both sides read the same OBJs, the low with those UVs), 1024^2. Blender: Cycles on the CPU,
AO bake selected to active, 128 samples, extrusion 0.05 and max ray distance 0.1 along the low's normals, AO
distance unlimited (as meshbake's default), the low hidden from the high's AO rays; its whole process (start-up,
OBJ import, bake, save) timed from outside (``blender_bake.py --job``). meshbake: the whole
``meshbake bake HIGH LOW -o OUT --maps ao --denoise auto`` process at its defaults (4 samples, 160 rays with
pyoidn installed, denoised chart by chart) from outside, and its report's stages. Target: meshbake <= 0.1x
Blender's wall time.

Accuracy on the sphere, against a reference of meshbake at 4096 rays, 4 samples, not denoised, on a subset of
the low's faces (every ``--every``-th, with the full low's vertex normals and ray distance: the same texels,
the same rays; an 80-ray bake of the subset against the full 80-ray bake checks they match bit for bit): mean
and p99 |AO - reference| over the subset's texels 2 texels inside its charts (meshbake as its 8-bit PNG,
Blender's float pixels quantised to 8 bits). On the floor beside a wall (bench_denoise.py's closed form, 64^2):
Blender at 128 samples (1 bake sample = the texel centre for meshbake; Blender jitters its samples over the
pixel, so the truth averaged over the texel is given too), and on bench_denoise.py's pitted height field (deep
concavities) against a 4096-ray meshbake reference of the same low, 64^2, 1 sample, with meshbake at its
default rays (denoised) beside it.

    nice python benchmarks/bench_blender_ao.py --blender /root/venv-bpy/bin/python [--samples 128] [--every 16]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))
sys.path.insert(0, str(HERE))
import side_by_side as sbs  # noqa: E402


def charts_inside(low, size, inset=2):
    """(H, W) texels whose centre is on the low's UV triangles, ``inset`` texels inside (row 0 = top)."""
    from meshbake.mesh.raster import UVRasteriser

    rec = UVRasteriser(low.visual.uv, low.faces, size, size, 1).band(0, size)
    m = np.zeros(size * size, bool)
    m[rec.texel] = True
    m = m.reshape(size, size)
    for _ in range(inset):
        e = m.copy()
        e[1:] &= m[:-1]
        e[:-1] &= m[1:]
        e[:, 1:] &= m[:, :-1]
        e[:, :-1] &= m[:, 1:]
        m = e
    return m


def errors(a, b, mask):
    e = np.abs(np.asarray(a, np.float64) - b)[mask]
    return float(e.mean()), float(np.quantile(e, 0.99))


def meshbake_process(high, low, out, size, extra=()):
    """The whole ``meshbake bake`` process, timed from outside; its report."""
    env = dict(os.environ)
    cmd = [sys.executable, "-m", "meshbake_cli.main", "bake", str(high), str(low), "-o", str(out), "--size",
           str(size), "--maps", "ao", "--denoise", "auto", "--quiet", *extra]
    t0 = time.perf_counter()
    run = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    if run.returncode:
        raise SystemExit(run.stderr[-3000:])
    report = json.loads(next(Path(out).glob("*report*.json")).read_text())
    return wall, report


def sphere(args, tmp):
    import trimesh
    from analytic import quantise
    from bench_bake import make_case

    import meshbake
    from meshbake.io.png_read import read_png

    size = args.size
    high, low = make_case()
    sbs.write_obj(tmp / "high.obj", high.vertices, high.faces, normals=high.vertex_normals)
    sbs.write_obj(tmp / "low.obj", low.vertices, low.faces, uv=low.visual.uv, normals=low.vertex_normals, weld=True)
    low_file = meshbake.load_mesh(tmp / "low.obj", "low")  # the low as both sides read it
    print(f"high {len(high.faces):,} triangles, low {len(low_file.faces):,} triangles, {size}^2; "
          f"load average {sbs.load_average()}", flush=True)
    out = {}
    wall, report = meshbake_process(tmp / "high.obj", tmp / "low.obj", tmp / "mb", size)
    ao_png = next((tmp / "mb").glob("*_ao.png"))
    mb = read_png(ao_png)[0]
    mb = mb[..., 0] if mb.ndim == 3 else mb
    ao_rays = report["map_rays"]["ao"]
    out["meshbake"] = dict(whole_process_s=round(wall, 2), ao_rays=ao_rays,
                           ao_rays_per_texel=round(ao_rays * 4 / report["samples"]), stages_s=report["timings_s"],
                           denoise=report.get("denoise"), load=sbs.load_average())
    print("meshbake", json.dumps(out["meshbake"]), flush=True)
    if args.blender:
        job = dict(name="ao", high=str(tmp / "high.obj"), low=str(tmp / "low.obj"), size=size,
                   samples=args.samples, margin=0, cage=False, extrusion=0.05, max_ray_distance=0.1,
                   passes=[dict(type="AO", npy=str(tmp / "blender_ao.npy"))])
        bl = sbs.run_blender(args.blender, job, tmp)
        bl["load"] = sbs.load_average()
        out["blender"] = bl
        print("Blender", json.dumps(bl), flush=True)
        out["ratio"] = round(wall / bl["whole_process_s"], 3)
        print(f"meshbake / Blender whole process: {out['ratio']:.3f} (target <= 0.1)", flush=True)
    if args.no_reference:
        return out
    # The reference: 4096 rays on a subset of the low's faces, the same texels and rays as the full low's.
    keep = np.arange(0, len(low_file.faces), args.every)
    sub = trimesh.Trimesh(low_file.vertices, low_file.faces[keep], vertex_normals=low_file.vertex_normals,
                          process=False, visual=trimesh.visual.TextureVisuals(uv=low_file.visual.uv))
    scene = meshbake.prepare_high(meshbake.load_mesh(tmp / "high.obj", "high"))
    d = report["ray_distance"]
    common = dict(size=size, samples=4, maps=["ao"], ray_distance=d, denoise="off")
    mask = charts_inside(sub, size)
    check_full = meshbake.bake(scene, low_file, ao_rays=80, **common).maps["ao"]
    check_sub = meshbake.bake(scene, sub, ao_rays=80, **common).maps["ao"]
    same = float(np.abs(check_full - check_sub)[mask].max())
    t0 = time.perf_counter()
    ref = meshbake.bake(scene, sub, ao_rays=4096, **common).maps["ao"]
    print(f"reference: 4096 rays, 4 samples, {mask.sum():,} texels of {len(keep)} faces, {time.perf_counter() - t0:.1f} s; "
          f"80-ray subset vs full bake max |diff| {same:.2e}; reference AO mean {ref[mask].mean():.4f}, "
          f"min {ref[mask].min():.4f}", flush=True)
    out["reference"] = dict(texels=int(mask.sum()), faces=len(keep), subset_vs_full_max_diff=same)
    out["meshbake"]["error_mean_p99"] = errors(mb, ref, mask)
    undenoised = quantise(check_full, 8)
    out["meshbake_80_rays_not_denoised_error_mean_p99"] = errors(undenoised, ref, mask)
    if args.blender:
        b = np.load(tmp / "blender_ao.npy")[..., 0]
        out["blender"]["error_mean_p99"] = errors(quantise(b, 8), ref, mask)
    print("accuracy (mean, p99) against the reference:", json.dumps(
        {k: v["error_mean_p99"] if isinstance(v, dict) and "error_mean_p99" in v else v
         for k, v in out.items() if k in ("meshbake", "blender", "meshbake_80_rays_not_denoised_error_mean_p99")}),
        flush=True)
    return out


def small_cases(args, tmp):
    """bench_denoise.py's two cases at 64^2, Blender at ``--samples`` against meshbake at its default rays (1 bake
    sample: the texel centre): the floor beside a wall against Lambert's closed form, the pitted height field
    against a 4096-ray meshbake bake of the same low (mean, p99 and the correlation of the AO's Laplacian)."""
    from analytic import flat_grid, quantise, texel_uv
    from test_denoise import laplacian_correlation, pitted
    from test_maps_raytraced import WALL, form_factor, texel_points

    import meshbake

    size = 64
    low = flat_grid(2)
    sbs.write_obj(tmp / "flat_low.obj", low.vertices, low.faces, uv=low.visual.uv, normals=low.vertex_normals)
    wall_v = np.vstack([low.vertices, WALL])
    wall_f = np.vstack([low.faces, np.array([[0, 1, 2], [0, 2, 3]]) + len(low.vertices)])
    sbs.write_obj(tmp / "wall_high.obj", wall_v, wall_f)
    pits = meshbake.load_mesh(pitted(), "high")  # with the vertex normals meshbake interpolates
    sbs.write_obj(tmp / "pits_high.obj", pits.vertices, pits.faces, normals=pits.vertex_normals)
    truth = 1.0 - form_factor(texel_points(size), WALL).reshape(size, size)
    n = 8  # the truth averaged over each texel, n x n points (Blender jitters its samples over the pixel)
    u, w = texel_uv(size, size)
    offs = ((np.arange(n) + 0.5) / n - 0.5) / size
    avg = np.zeros((size, size))
    for du in offs:
        for dv in offs:
            p = np.column_stack([u.ravel() + du, w.ravel() + dv, np.zeros(u.size)])
            avg += 1.0 - form_factor(p, WALL).reshape(size, size)
    avg /= n * n
    kw = dict(size=size, samples=1, maps=["ao"], padding=0)
    ref = meshbake.bake(pits, low, ao_rays=4096, denoise="off", ray_distance=0.4, **kw).maps["ao"]
    interior = np.zeros((size, size), bool)
    interior[3:-3, 3:-3] = True
    every = np.ones((size, size), bool)
    wall_high = meshbake.load_mesh(tmp / "wall_high.obj", "high")
    mb_wall = meshbake.bake(wall_high, low, denoise="auto", ray_distance=0.1, **kw)
    mb_pits = meshbake.bake(pits, low, denoise="auto", ray_distance=0.4, **kw)
    res = {"meshbake": {"ao_rays": mb_wall.report["map_rays"]["ao"] // size ** 2,
                        "wall_vs_centre": errors(quantise(mb_wall.maps["ao"], 8), truth, every),
                        "wall_vs_texel_average": errors(quantise(mb_wall.maps["ao"], 8), avg, every),
                        "pits": errors(quantise(mb_pits.maps["ao"], 8), ref, every),
                        "pits_laplacian": laplacian_correlation(mb_pits.maps["ao"], ref, interior)}}
    if args.blender:
        out = {}
        for name, high, reach in (("wall", "wall_high.obj", 0.1), ("pits", "pits_high.obj", 0.4)):
            job = dict(name=name, high=str(tmp / high), low=str(tmp / "flat_low.obj"), size=size,
                       samples=args.samples, margin=0, cage=False, extrusion=0.05, max_ray_distance=reach + 0.05,
                       passes=[dict(type="AO", npy=str(tmp / f"{name}_ao.npy"))])
            sbs.run_blender(args.blender, job, tmp)
            out[name] = np.load(tmp / f"{name}_ao.npy")[..., 0].astype(np.float64)
        res["blender"] = {"samples": args.samples,
                          "wall_vs_centre": errors(quantise(out["wall"], 8), truth, every),
                          "wall_vs_texel_average": errors(quantise(out["wall"], 8), avg, every),
                          "pits": errors(quantise(out["pits"], 8), ref, every),
                          "pits_laplacian": laplacian_correlation(out["pits"], ref, interior)}
    for who, r in res.items():
        print(f"{who:8s} 64^2: wall mean/p99 vs the closed form at texel centres {r['wall_vs_centre'][0]:.4f}/"
              f"{r['wall_vs_centre'][1]:.4f} (vs averaged over the texel {r['wall_vs_texel_average'][0]:.4f}/"
              f"{r['wall_vs_texel_average'][1]:.4f}); pits vs 4096 rays {r['pits'][0]:.4f}/{r['pits'][1]:.4f}, "
              f"Laplacian correlation {r['pits_laplacian']:.3f}", flush=True)
    return res


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--blender", default=None, help="a Python with bpy (Blender 5.0.1)")
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--samples", type=int, default=128, help="Blender's AO samples")
    ap.add_argument("--every", type=int, default=16, help="the reference's subset: every n-th low face")
    ap.add_argument("--no-reference", action="store_true", help="times only")
    ap.add_argument("--skip-sphere", action="store_true", help="only the small cases (wall, pits)")
    ap.add_argument("--skip-small", action="store_true", help="only the sphere")
    args = ap.parse_args()
    if not args.blender:
        print("Blender skipped: give --blender PY (a Python with bpy) to bake in Blender side by side")
    with tempfile.TemporaryDirectory(prefix="meshbake-blender-ao-") as tmp:
        tmp = Path(tmp)
        out = {}
        if not args.skip_sphere:
            out["sphere"] = sphere(args, tmp)
        if not args.skip_small:
            out["small"] = small_cases(args, tmp)
    print(json.dumps(out))
    print(f"load average {sbs.load_average()}")


if __name__ == "__main__":
    main()
