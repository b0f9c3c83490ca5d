"""Denoised AO at the default rays against 128 rays without, on closed-form and concave cases.

Cases: the floor beside a wall (tests/test_maps_raytraced.py, Lambert's form factor, exact) and a
pitted height field (tests/test_denoise.py) against a 4096-ray bake of the same low. For each
ray count: wall seconds of the whole bake, mean / p99 error and, on the pits, the correlation of
the AO's Laplacian with the reference's over the interior (detail kept). Picks the fewest rays
meeting mean <= 0.005, p99 <= 0.015 (wall) and mean <= 0.008, p99 <= 0.03, Laplacian >= 0.9 (pits)
at every map size (64^2, where 128 undenoised rays reach a Laplacian correlation of 0.87, and 96^2,
where the pits are finer against the texels and they reach only 0.63): the denoiser's default.

    nice -n 10 python benchmarks/bench_denoise.py [--size 64,96] [--rays 96,112,128,160,192]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent.parent / "tests"))
from analytic import flat_grid, quantise  # noqa: E402
from figures import laplacian_correlation  # noqa: E402
from test_denoise import pitted  # noqa: E402
from test_maps_raytraced import WALL, form_factor, mesh, texel_points  # noqa: E402

import meshbake  # noqa: E402


def timed(high, low, **kw):
    t0 = time.perf_counter()
    r = meshbake.bake(high, low, **kw)
    return time.perf_counter() - t0, r.maps["ao"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", default="64,96", help="map sizes: every one must meet the targets")
    ap.add_argument("--rays", default="96,112,128,160,192")
    args = ap.parse_args()
    counts = [int(x) for x in args.rays.split(",")]
    met = None
    for size in (int(x) for x in args.size.split(",")):
        ok = set(_one_size(size, counts))
        print(f"{size}^2: rays meeting every target: {sorted(ok)}")
        met = ok if met is None else met & ok
    print("fewest rays meeting every target at every size:", min(met) if met else None)


def _one_size(size, counts):
    """The ray counts meeting every target at ``size``^2 (each row printed)."""
    import trimesh

    low = flat_grid(2)
    wall = trimesh.util.concatenate([mesh(low.vertices, low.faces), mesh(WALL, [[0, 1, 2], [0, 2, 3]])])
    truth = 1.0 - form_factor(texel_points(size), WALL).reshape(size, size)
    pits = pitted()
    kw = dict(size=size, samples=1, maps=["ao"], padding=0)
    ref = timed(pits, low, ao_rays=4096, denoise="off", ray_distance=0.4, **kw)[1]
    interior = np.zeros((size, size), bool)
    interior[3:-3, 3:-3] = True
    ok = []
    for rays, mode in [(128, "off")] + [(n, "on") for n in counts]:
        tw, aw = timed(wall, low, ao_rays=rays, denoise=mode, ray_distance=0.1, **kw)
        tp, ap_ = timed(pits, low, ao_rays=rays, denoise=mode, ray_distance=0.4, **kw)
        ew, ep = np.abs(quantise(aw, 8) - truth), np.abs(ap_ - ref)
        lap = laplacian_correlation(ap_, ref, interior)
        fig = (ew.mean(), np.quantile(ew, 0.99), ep.mean(), np.quantile(ep, 0.99), lap)
        print(f"{size:4d}^2 {rays:5d} rays denoise {mode:3s}: wall {tw:.2f}s mean {fig[0]:.4f} p99 {fig[1]:.4f} | "
              f"pits {tp:.2f}s mean {fig[2]:.4f} p99 {fig[3]:.4f} laplacian {fig[4]:.3f}")
        if mode == "on" and fig[0] <= 0.005 and fig[1] <= 0.015 and fig[2] <= 0.008 and fig[3] <= 0.03 and lap >= 0.9:
            ok.append(rays)
    return ok


if __name__ == "__main__":
    main()
