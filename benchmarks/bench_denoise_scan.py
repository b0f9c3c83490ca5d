"""Denoised AO on a real scan with deep concavities against a 4096-ray reference (issue 22).

The scan: the koala (/work/shared/assets/koala/koala.obj, 99,994 triangles, CC BY 3.0, credit
"YahooJAPAN (Thingiverse thing:182225), via odedstein-meshes"), decimated with meshbake's own
``meshbake.decimate`` (default 20,000 triangles) and unwrapped with ``meshbake.unwrap`` (xatlas, in
its child process); ``--scan bunny``: the Stanford bunny instead, ``--scan PATH`` another scan. AO of that low onto itself (high = the low; ``--high scan`` bakes the full scan
onto the low instead), 512^2, 1 sample per texel, padding 4, against a 4096-ray bake of the same.
Rows: the default (``DENOISED_AO_RAYS``, denoised), 128 rays undenoised, 1024 rays undenoised, a Gaussian
blur (sigma ``--sigma``) of the 128 rays, each chart blurred on its own like the denoiser
(``--rays`` adds denoised rows at other counts). Figures: mean and p99 of |AO - reference| over
the charts' texels, and the correlation of the AO's Laplacian with the reference's over the chart
interiors (tests/figures.py). Targets: mean <= 0.008, p99 <= 0.03, Laplacian >= 0.9.

    nice -n 10 python benchmarks/bench_denoise_scan.py [--scan koala|bunny] [--faces 20000] [--size 512]
        [--high low|scan] [--rays 64,96] [--sigma 1.0]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent.parent / "tests"))
from figures import chart_blur, chart_interiors, errors, laplacian_correlation  # noqa: E402

import meshbake  # noqa: E402

SCANS = {"koala": Path("/work/shared/assets/koala/koala.obj"),  # CC BY 3.0, see the docstring
         "bunny": Path("/work/shared/assets/bunny/stanford-bunny.obj")}  # Stanford 3D Scanning Repository
TARGETS = {"mean": 0.008, "p99": 0.03, "laplacian": 0.9}


def scan_low(faces, size, padding=4, name="koala"):
    """The scan decimated to ``faces`` triangles and unwrapped for a ``size``^2 map; and the scan."""
    scan = meshbake.load_mesh(SCANS.get(name, name))
    t0 = time.perf_counter()
    low = meshbake.decimate(scan, faces=faces)
    t1 = time.perf_counter()
    low = meshbake.unwrap(low, size=(size, size), padding=padding)
    t2 = time.perf_counter()
    print(json.dumps({"scan_faces": len(scan.faces), "low_faces": len(low.faces),
                      "charts": low.metadata["unwrap_info"]["charts"],
                      "decimate_s": round(t1 - t0, 2), "unwrap_s": round(t2 - t1, 2)}), flush=True)
    return scan, low


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scan", default="koala", help="koala, bunny or the path of another scan")
    ap.add_argument("--faces", type=int, default=20000)
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--high", choices=("low", "scan"), default="low")
    ap.add_argument("--rays", default="", help="more denoised rows, e.g. 64,96")
    ap.add_argument("--sigma", type=float, default=1.0)
    ap.add_argument("--ref-rays", type=int, default=4096)
    args = ap.parse_args()
    size = args.size
    scan, low = scan_low(args.faces, size, name=args.scan)
    high = low if args.high == "low" else scan
    interior, chart = chart_interiors(low, size)
    inside = chart >= 0
    kw = dict(size=size, samples=1, maps=["ao"], padding=4)

    def bake(rays, mode):
        t0 = time.perf_counter()
        r = meshbake.bake(high, low, ao_rays=rays, denoise=mode, **kw)
        return r.maps["ao"].astype(np.float64), time.perf_counter() - t0, r.report

    ref, t_ref, _ = bake(args.ref_rays, "off")
    print(json.dumps({"case": "reference", "rays": args.ref_rays, "seconds": round(t_ref, 1), "high": args.high,
                      "size": size, "chart_texels": int(inside.sum()), "interior_texels": int(interior.sum()),
                      "ao_below_0.5": round(float((ref[inside] < 0.5).mean()), 3),
                      "ao_min": round(float(ref[inside].min()), 3)}), flush=True)
    rows = [("default", None, "auto"), ("plain", 128, "off"), ("plain", 1024, "off")]
    rows += [("denoised", int(n), "on") for n in args.rays.split(",") if n]
    raw128 = None
    for label, rays, mode in rows:
        ao, t, report = bake(rays, mode) if rays else bake(None, mode)
        if rays == 128 and mode == "off":
            raw128 = ao
        mean, p99 = errors(ao, ref, inside)
        fig = {"case": label, "rays": report["map_rays"]["ao"] // int(inside.sum()) if rays is None else rays,
               "denoised": bool(report["denoise"]), "seconds": round(t, 2), "mean": round(mean, 4),
               "p99": round(p99, 4), "laplacian": round(laplacian_correlation(ao, ref, interior), 3)}
        if label == "default":
            fig["meets_targets"] = mean <= TARGETS["mean"] and p99 <= TARGETS["p99"] and \
                fig["laplacian"] >= TARGETS["laplacian"]
        print(json.dumps(fig), flush=True)
    blurred = chart_blur(raw128, chart, args.sigma)
    mean, p99 = errors(blurred, ref, inside)
    print(json.dumps({"case": f"gaussian blur sigma {args.sigma} of 128 rays", "mean": round(mean, 4),
                      "p99": round(p99, 4), "laplacian": round(laplacian_correlation(blurred, ref, interior), 3)}))


if __name__ == "__main__":
    main()
