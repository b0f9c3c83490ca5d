"""AO bake speed against a floor measured in the same run: as many occlusion rays cast straight through embreex.

Case (issue 9): the 327,680-triangle bumpy sphere of ``bench_bake.py`` onto its 1,280-triangle
icosphere at 1024^2, 4 samples, 128 AO rays per texel (spread over the samples), the high
prepared once (``prepare_high``) so neither side pays for the BVH. The floor casts the same
number of occlusion rays (``query="OCCLUDED"``) on all cores with embreex alone: a block of the
bake's own kind of rays (cosine-weighted from hit points on the high, built outside the timing)
cast over and over. Each round times the normal maps, the AO bake, a floor, the AO + normal
maps bake and a floor (the machine may be shared: a bake's ratio uses the floors run next to it),
``--repeat`` rounds. Prints wall times, rays/s and the median ratios of

- the AO bake to the floor (target <= 1.3), and
- the bake of normal + object_normal + ao to the floor: the primary rays and hits are shared,
  so the normal maps should add little beyond the AO rays.

    nice -n 10 python benchmarks/bench_ao.py [--size 1024] [--rays 128]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

import meshbake
from meshbake.core.threads import default_threads
from meshbake.maps.ao import LIFT
from meshbake.maps.hemisphere import directions

sys.path.insert(0, str(Path(__file__).parent))
from bench_bake import make_case  # noqa: E402

_BLOCK = 1 << 22


def floor_rays(scene, rays, seed=0):
    """A block of occlusion rays like the bake's: from random points on the high, cosine-weighted."""
    rng = np.random.default_rng(seed)
    n = _BLOCK // rays
    face = rng.integers(0, len(scene.faces), n)
    b = rng.dirichlet((1, 1, 1), n).astype(np.float32)
    v = scene.vertices[scene.faces[face]]  # (n, 3 corners, 3)
    p = np.einsum("nc,ncx->nx", b, v)
    ng = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    ng /= np.linalg.norm(ng, axis=1, keepdims=True)
    d, owner = directions(ng.T, ng.T, np.arange(n), np.zeros(n, np.int64), rays, 1)
    origin = np.repeat((p + LIFT * scene.diagonal * ng).astype(np.float32), rays, axis=0)
    return np.ascontiguousarray(origin), np.ascontiguousarray(d)


def floor(scene, origins, dirs, total, threads):
    """Seconds to cast ``total`` occlusion rays (the block, repeated) on ``threads`` threads."""
    chunk = 1 << 15
    reach = np.full(chunk, np.finfo(np.float32).max, np.float32)
    starts = [s % len(origins) for s in range(0, total, chunk)]

    def cast(s):
        sl = slice(s, s + chunk)
        return scene.scene.run(origins[sl], dirs[sl], dists=reach[: len(origins[sl])].copy(), query="OCCLUDED")

    t0 = time.perf_counter()
    with ThreadPoolExecutor(threads) as pool:
        list(pool.map(cast, starts))
    return time.perf_counter() - t0


def timed_bake(high, low, **kw):
    t0 = time.perf_counter()
    result = meshbake.bake(high, low, **kw)
    return time.perf_counter() - t0, result


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--rays", type=int, default=128)
    ap.add_argument("--samples", type=int, default=4)
    ap.add_argument("--repeat", type=int, default=3, help="rounds (the median ratio and best times are printed)")
    args = ap.parse_args()
    threads = default_threads()
    high, low = make_case()
    scene = meshbake.prepare_high(high)
    print(f"high {len(high.faces)} triangles, low {len(low.faces)} triangles, {threads} threads, "
          f"{args.size}^2, {args.samples} samples, {args.rays} AO rays per texel")
    common = dict(size=args.size, samples=args.samples, ao_rays=args.rays)
    origins, dirs = floor_rays(scene, args.rays)
    events = []  # (what, seconds, AO rays) in the order they ran
    for _ in range(args.repeat):  # interleaved, each bake between two floors: the machine is shared
        events.append(("normals", timed_bake(scene, low, size=args.size, samples=args.samples,
                                             maps=["normal", "object_normal"])[0], 0))
        for key, maps in (("ao", ["ao"]), ("both", ["normal", "object_normal", "ao"])):
            seconds, result = timed_bake(scene, low, maps=maps, **common)
            rays = result.report["map_rays"]["ao"]
            events.append((key, seconds, rays))
            events.append(("floor", floor(scene, origins, dirs, rays, threads), rays))
    times = {k: [t for what, t, _ in events if what == k] for k in ("normals", "ao", "both", "floor")}
    ratios = {"ao": [], "both": []}
    for i, (what, seconds, _) in enumerate(events):
        if what in ratios:  # against the floors run just before (if any) and just after
            near = [events[j][1] for j in (i - 1, i + 1) if 0 <= j < len(events) and events[j][0] == "floor"]
            ratios[what].append(seconds / np.mean(near))
    best = {k: min(v) for k, v in times.items()}
    median = {k: float(np.median(v)) for k, v in ratios.items()}
    print(f"occlusion rays: {rays:,}")
    print(f"floor (embreex occluded, {threads} threads): best {best['floor']:.2f} s, "
          f"{rays / best['floor'] / 1e6:.2f} M rays/s")
    print(f"bake ao: best {best['ao']:.2f} s, {rays / best['ao'] / 1e6:.2f} M rays/s; ratio_vs_floor "
          f"{median['ao']:.2f} (median over rounds of bake / the floors next to it; target <= 1.3), "
          f"{best['ao'] / best['floor']:.2f} best to best")
    print(f"bake normal+object_normal+ao: best {best['both']:.2f} s; ratio_vs_floor {median['both']:.2f} median, "
          f"{best['both'] / best['floor']:.2f} best to best; normal maps alone best {best['normals']:.2f} s")
    rounds = {**times, **{f"ratio_{k}": v for k, v in ratios.items()}}
    print(f"per round: {json.dumps({k: [round(x, 2) for x in v] for k, v in rounds.items()})}")


if __name__ == "__main__":
    main()
