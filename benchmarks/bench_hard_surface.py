"""Issue 20's hard-surface case (tests/hard_surface_case.py) at 1024^2, 4 samples: the figures of
--skew auto, --ray-normals averaged (skew off), mesh (skew off) and --cage auto, and the time of
--skew auto and --cage auto against the plain bake (skew off, no cage) and of --cage auto against the
default bake (skew auto), best and median of REPEATS interleaved runs, wall and CPU (target <= +10 %).

``--blender PY`` (a Python with ``bpy``, Blender 5.0.1: not a project dependency) adds Blender's bake of the
same case, judged by the same figure code (``hard_surface_case.measure``): the meshes written as OBJ (the same
positions and UVs; the low welded at shared positions with its split normals as custom normals, the high with
the vertex normals meshbake interpolates), Cycles on the CPU, selected to active, 4 samples, a tangent-space
normal map saved as a 16-bit Non-Color PNG, without a cage (extrusion 0.15 along the low's split normals, max
ray distance 0.3) and with one (Blender's "Cage": the low inflated by 0.15 along its averaged normals). The
tangent map is decoded to object space with the low's MikkTSpace frames (one per face here: T = dP/du,
B = dP/dv, OpenGL +Y, rows flipped from Blender's bottom-left origin) and checked against Blender's own
object-space bake; Blender has no height bake, so the height comes from a bake of the high's hit position (an
emission of the position, selected to active), and the misses are the texels Blender left unbaked. A flat case
(the low's box onto itself, 0.4 % smaller) checks the decoding gives (0.5, 0.5, 1).

    PYTHONPATH=. python benchmarks/bench_hard_surface.py [SIZE] [REPEATS] [--blender PY]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import hard_surface_case as hs  # noqa: E402
import side_by_side as sbs  # noqa: E402

import meshbake  # noqa: E402

CASES = {
    "skew auto": dict(skew="auto"),
    "averaged (skew off)": dict(skew="off", ray_normals="averaged"),
    "mesh (skew off)": dict(skew="off", ray_normals="mesh"),
    "cage auto": dict(skew="off", cage="auto"),
}
EXTRUSION, MAX_RAY = 0.15, 0.3  # above the tallest detail (0.124 over the low's face); twice that back
BLENDER = {
    "Blender, no cage": dict(cage=False, extrusion=EXTRUSION, max_ray_distance=MAX_RAY),
    "Blender, cage": dict(cage=True, extrusion=EXTRUSION, max_ray_distance=0.0),
}


def line(name, m, extra=""):
    worst = max(m["details"], key=lambda d: d["offset_texels"])
    return (f"{name:22s} detail offset max {worst['offset_texels']:.3f} texel, IoU min "
            f"{min(d['iou'] for d in m['details']):.3f}, edge p90 {m['edge_p90_deg']:.2f} deg, misses "
            f"{m['misses']}, flat p99 {m['flat_p99_deg']:.3f} deg{extra}")


def meshbake_side(size, repeats):
    high, low = hs.high_mesh(), hs.low_box()
    scene = meshbake.prepare_high(high)  # the scene built once: the times compare the bakes themselves
    common = dict(size=size, samples=4, maps=["object_normal", "height"], padding=4)
    wall, cpu, figures, results = {name: [] for name in CASES}, {name: [] for name in CASES}, {}, {}
    for _ in range(repeats):  # the cases interleaved: a slow spell of the machine hits them all
        for name, kw in CASES.items():
            t, c = time.perf_counter(), time.process_time()
            results[name] = meshbake.bake(scene, low, **common, **kw)
            wall[name].append(time.perf_counter() - t)
            cpu[name].append(time.process_time() - c)
    for name, result in results.items():
        figures[name] = m = hs.measure(result, size)
        print(line(name, m, f", ray distance {result.report['ray_distance']:.4f} "
                            f"({result.report['ray_distance_source']}), {min(wall[name]):.2f} s"), flush=True)
    overhead = {}
    # --skew auto against the same bake with --skew off; --cage auto against that and against the bake it is
    # added to by default (--skew auto: a cage turns the skew off)
    for name, base, key in (("skew auto", "averaged (skew off)", "skew_auto"),
                            ("cage auto", "averaged (skew off)", "cage_auto"),
                            ("cage auto", "skew auto", "cage_auto_vs_default")):
        for what, series in (("wall_best", wall), ("wall_median", wall), ("cpu_best", cpu), ("cpu_median", cpu)):
            pick = min if what.endswith("best") else np.median
            overhead[f"{key}_{what}"] = round(float(pick(series[name]) / pick(series[base]) - 1), 3)
    print(json.dumps(overhead))
    return figures


def face_frames(size):
    """(H, W) face index of each texel whose centre is on an island (-1 elsewhere), and the per-face
    (T, B, N) of the low: u runs along sign * p[ia], v along p[ib] (hard_surface_case.face_uv)."""
    index = np.full((size, size), -1)
    frames = []
    for i, (axis, sign) in enumerate(hs.FACES):
        ia, ib = hs.in_plane(axis)
        t, b, n = np.zeros(3), np.zeros(3), np.zeros(3)
        t[ia], b[ib], n[axis] = sign, 1.0, sign
        assert np.allclose(np.cross(n, t), b)  # right-handed: MikkTSpace's sign +1
        frames.append((t, b, n))
        index[hs.face_texels(i, size)] = i
    return index, frames


class BlenderResult:
    """What ``hs.measure`` reads of a bake, from Blender's images."""

    def __init__(self, tangent_png, object_npy, position_npy, size):
        from meshbake.io.png_read import read_png

        index, frames = face_frames(size)
        t = read_png(tangent_png)[0][..., :3] * 2.0 - 1.0  # row 0 at the top: the PNG's own order
        normal = np.zeros((size, size, 3))
        normal[..., 2] = 1.0
        height = np.zeros((size, size))
        p = np.load(position_npy)
        hit = p[..., :3].max(axis=2) > 0.1  # the emission is 0.25 P + 0.5 in [0.25, 0.75]; unbaked = 0
        position = (p[..., :3].astype(np.float64) - 0.5) * 4.0
        for i, (tb, bb, nb) in enumerate(frames):
            m = index == i
            normal[m] = t[m, 0:1] * tb + t[m, 1:2] * bb + t[m, 2:3] * nb
            axis, sign = hs.FACES[i]
            height[m & hit] = sign * position[m & hit, axis] - hs.HALF
        normal /= np.linalg.norm(normal, axis=2, keepdims=True)
        self.maps = {"object_normal": normal, "height": height}
        self.report = {"misses": int(((index >= 0) & ~hit).sum())}
        obj = np.load(object_npy)[..., :3].astype(np.float64) * 2.0 - 1.0
        obj /= np.maximum(np.linalg.norm(obj, axis=2, keepdims=True), 1e-12)
        on = (index >= 0) & hit
        cos = np.clip(np.sum(obj[on] * normal[on], axis=1), -1, 1)
        self.tangent_vs_object_deg = np.degrees(np.arccos(cos))


def blender_side(python, size, workdir):
    workdir = Path(workdir)
    high, low = hs.high_mesh(), hs.low_box()
    high = meshbake.load_mesh(high, "high")  # the vertex normals meshbake interpolates, written as the OBJ's
    sbs.write_obj(workdir / "low.obj", low.vertices, low.faces, uv=low.visual.uv, normals=low.vertex_normals,
                  weld=True)
    sbs.write_obj(workdir / "high.obj", high.vertices, high.faces, normals=high.vertex_normals)
    sbs.write_obj(workdir / "flat_high.obj", low.vertices * (hs.HIGH_HALF / hs.HALF), low.faces,
                  normals=low.vertex_normals)
    figures = {}

    def passes(stem):
        return [dict(type="NORMAL", space="TANGENT", png=str(workdir / f"{stem}_normal.png")),
                dict(type="NORMAL", space="OBJECT", npy=str(workdir / f"{stem}_object.npy")),
                dict(type="POSITION", npy=str(workdir / f"{stem}_position.npy"))]

    flat = sbs.run_blender(python, dict(name="flat", high=str(workdir / "flat_high.obj"), low=str(workdir / "low.obj"),
                                        size=size, samples=4, margin=0, **BLENDER["Blender, no cage"],
                                        passes=passes("flat")), workdir)
    from meshbake.io.png_read import read_png

    index, _ = face_frames(size)
    inner = np.zeros((size, size), bool)
    for i in range(6):
        inner |= hs.face_texels(i, size, 2.0)
    tex = read_png(workdir / "flat_normal.png")[0][..., :3]
    dev = np.abs(tex[inner] - [0.5, 0.5, 1.0]).max()
    print(f"flat check: Blender's tangent map over the islands' interiors {np.round(tex[inner].mean(axis=0), 5)}, "
          f"max |texel - (0.5, 0.5, 1)| {dev:.2e} ({flat['blender']}, {flat['whole_process_s']:.1f} s)")
    for name, kw in BLENDER.items():
        stem = "cage" if kw["cage"] else "nocage"
        run = sbs.run_blender(python, dict(name=stem, high=str(workdir / "high.obj"), low=str(workdir / "low.obj"),
                                           size=size, samples=4, margin=0, **kw, passes=passes(stem)), workdir)
        res = BlenderResult(workdir / f"{stem}_normal.png", workdir / f"{stem}_object.npy",
                            workdir / f"{stem}_position.npy", size)
        figures[name] = m = hs.measure(res, size)
        print(line(name, m, f", tangent map decoded vs Blender's object-space bake p99 "
                            f"{np.percentile(res.tangent_vs_object_deg, 99):.3f} deg; normal bake "
                            f"{run['bake_normal_tangent_s']:.2f} s, whole process {run['whole_process_s']:.1f} s "
                            f"(3 bakes)"), flush=True)
        # Blender finds the high under each pixel's centre once (its samples only jitter the shading), so a
        # footprint's edge texels are all or nothing: the same figures against the truth at texel centres.
        centre = hs.measure(res, size, samples=1)
        print("  against the footprint at texel centres (samples=1): " + ", ".join(
            f"offset {d['offset_texels']:.3f} IoU {d['iou']:.3f}" for d in centre["details"]), flush=True)
    return figures


def table(figures):
    print("\n| bake | detail offset max (texel) | IoU min | edge p90 (deg) | misses | flat p99 (deg) |")
    print("|---|---|---|---|---|---|")
    for name, m in figures.items():
        print(f"| {name} | {max(d['offset_texels'] for d in m['details']):.3f} | "
              f"{min(d['iou'] for d in m['details']):.3f} | {m['edge_p90_deg']:.2f} | {m['misses']} | "
              f"{m['flat_p99_deg']:.3f} |")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("size", nargs="?", type=int, default=1024)
    ap.add_argument("repeats", nargs="?", type=int, default=3)
    ap.add_argument("--blender", default=None, help="a Python with bpy (Blender 5.0.1): bake the case there too")
    ap.add_argument("--blender-only", action="store_true", help="skip meshbake's bakes")
    args = ap.parse_args()
    print(f"load average {sbs.load_average()}")
    figures = {} if args.blender_only else meshbake_side(args.size, args.repeats)
    if args.blender:
        with tempfile.TemporaryDirectory(prefix="meshbake-blender-") as tmp:
            figures.update(blender_side(args.blender, args.size, tmp))
    else:
        print("Blender skipped: give --blender PY (a Python with bpy) to bake the case in Blender too")
    table(figures)
    print(f"load average {sbs.load_average()}")


if __name__ == "__main__":
    main()
