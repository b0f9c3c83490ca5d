"""Bake groups cost (issue 13): a 12-part asset baked by name against the same asset merged.

Case: 12 heightfield patches (each high a 200x200 grid, 79,202 triangles, 950k in all; each
low a flat 8x8 grid) laid out 4 x 3 in space and in UV, 1024^2, 4 samples, normal +
object_normal, auto ray distance. "grouped" is ``match="by-name"`` (one Embree scene per group,
an auto ray distance per group), "merged" the same meshes with ``match="off"`` (one scene, one
distance): the floor, measured in the same run. Each is timed ``--repeat`` times, interleaved,
the best kept. Prints both wall times and the ratio grouped / merged (target <= 1.1).

    nice -n 10 python benchmarks/bench_groups.py [--size 1024] [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import trimesh

import meshbake

COLS, ROWS = 4, 3


def patch(n, amp, seed):
    """(high, low) of one part: z = amp sin(kx x) cos(ky y) over the unit square, and a flat grid."""
    rng = np.random.default_rng(seed)
    kx, ky = 2 * np.pi * rng.uniform(1, 2), 2 * np.pi * rng.uniform(1, 2)
    t = np.linspace(0.0, 1.0, n)
    X, Y = np.meshgrid(t, t)
    H = np.column_stack([X.ravel(), Y.ravel(), (amp * np.sin(kx * X) * np.cos(ky * Y)).ravel()])
    m = 9
    s = np.linspace(0.0, 1.0, m)
    X, Y = np.meshgrid(s, s)
    L = np.column_stack([X.ravel(), Y.ravel(), np.zeros(m * m)])
    return (H, _grid_faces(n)), (L, _grid_faces(m), L[:, :2].copy())


def _grid_faces(n):
    i = np.arange(n * n).reshape(n, n)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, 1:].ravel(), i[1:, :-1].ravel()
    return np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])


def make_case(n=200):
    high, low = trimesh.Scene(), trimesh.Scene()
    for k in range(COLS * ROWS):
        col, row = k % COLS, k // COLS
        (hv, hf), (lv, lf, uv) = patch(n, 0.03, k)
        offset = np.array([1.2 * col, 1.2 * row, 0.0])
        high.add_geometry(trimesh.Trimesh(hv + offset, hf, process=False), node_name=f"part{k}_high")
        cell = (uv * 0.9 + 0.05 + [col, row]) / [COLS, ROWS]  # each part its own UV cell
        low.add_geometry(trimesh.Trimesh(lv + offset, lf, visual=trimesh.visual.TextureVisuals(uv=cell),
                                         process=False), node_name=f"part{k}_low")
    return high, low


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    high, low = make_case()
    kw = dict(size=args.size, maps=("normal", "object_normal"), unwrap="never")
    best = {"merged": np.inf, "grouped": np.inf}
    for _ in range(args.repeat):
        for name, match in (("merged", "off"), ("grouped", "by-name")):
            t0 = time.perf_counter()
            r = meshbake.bake(high, low, match=match, **kw)
            best[name] = min(best[name], time.perf_counter() - t0)
            if name == "grouped":
                assert len(r.report["groups"]) == COLS * ROWS
    print(f"12 parts, {COLS * ROWS * 2 * 199 ** 2:,} high triangles, {args.size}^2, best of {args.repeat}")
    print(f"merged (one scene, match off): {best['merged']:.2f} s")
    print(f"grouped (by name, 12 scenes):  {best['grouped']:.2f} s")
    print(f"ratio grouped / merged: {best['grouped'] / best['merged']:.3f} (target <= 1.1)")


if __name__ == "__main__":
    main()
