"""From per-texel sums to finished maps and the bake report.

Contract
- A texel's value is the average over its samples whose rays hit; a chart
  texel (covered by a UV triangle) whose rays all missed is a miss, filled
  from the nearest hit texel; texels outside the charts are padded from the
  nearest hit texel up to ``padding`` texels away; the rest is background:
  (0, 0, 1) for the tangent-space map, (0, 0, 0) (mid grey) for object
  space, height 0.
- The report's keys: settings, timings_s (per stage and total), rays,
  hit_fraction (hit samples / covered samples), coverage (chart texels /
  all texels), misses (chart texels with no hit), ray_distance (and its
  source), maps (per map its file once saved, and min/max for height),
  mesh counts and warnings.
"""

from __future__ import annotations

import time

import numpy as np

from .interp import normalised
from .errors import MeshbakeError
from .pad import apply_padding, padding_plan


_BAND = 1 << 20  # texels normalised per step: temporaries stay small at 8192^2


def _vector_map(acc_vectors, hit_idx, n_texels, background):
    """Normalised per-texel averages on hit texels, ``background`` elsewhere: (n, 3) float32."""
    out = np.empty((n_texels, 3), dtype=np.float32)
    out[:] = background
    for s in range(0, len(hit_idx), _BAND):
        idx = hit_idx[s:s + _BAND]
        out[idx] = normalised(acc_vectors[idx].T).T
    return out


def _maps(acc, width, height, plan, names):
    shape2 = (height, width)
    n = width * height
    hit_idx = np.flatnonzero(acc.hits > 0)
    out = {}
    if acc.ts is not None:
        ts = _vector_map(acc.ts, hit_idx, n, (0.0, 0.0, 1.0))
        out["normal"] = apply_padding(ts.reshape(height, width, 3), plan, in_place=True)
    if acc.obj is not None:
        obj = _vector_map(acc.obj, hit_idx, n, 0.0)
        out["object_normal"] = apply_padding(obj.reshape(height, width, 3), plan, in_place=True)
    if acc.height is not None:
        h = np.zeros(n, dtype=np.float64)
        h[hit_idx] = acc.height[hit_idx] / acc.hits[hit_idx]
        out["height"] = apply_padding(h.reshape(shape2), plan, in_place=True)
    if "misses" in names:
        out["misses"] = ((acc.covered > 0) & (acc.hits == 0)).reshape(shape2).astype(np.float32)
    return {k: out[k] for k in names if k in out}


def _warnings(warn, counts, rasteriser, miss_texels, chart_texels):
    if rasteriser.degenerate_faces:
        warn.append(f"{rasteriser.degenerate_faces} low faces have zero UV area and were not baked")
    if counts["overlap"]:
        warn.append(f"overlapping UVs: {counts['overlap']} samples are covered by more than one face "
                    "(the later face wins)")
    if miss_texels:
        pct = 100.0 * miss_texels / max(chart_texels, 1)
        warn.append(f"{miss_texels} chart texels ({pct:.2f}%) had no ray hit and were filled from "
                    "their neighbours; check the ray distance or use a cage (write the 'misses' map to see them)")
    return warn


def finish(acc, baker, rasteriser, settings, low, frames, timer, warn, start, *, distance,
           distance_source, high_mesh):
    from .pipeline import BakeResult

    width, height = settings.size
    counts = baker.counts
    if counts["samples"] == 0:
        raise MeshbakeError("the low mesh's UVs cover no texel of the map (are the UVs inside [0, 1]?)")
    if counts["hits"] == 0:
        raise MeshbakeError(f"no ray hit the high mesh (0% of {counts['rays']} rays): the meshes do not "
                            "overlap; check their scale, units and placement, or give --ray-distance/--cage")
    t0 = time.perf_counter()
    covered = (acc.covered > 0).reshape(height, width)
    hit = (acc.hits > 0).reshape(height, width)
    plan = padding_plan(hit, settings.padding, fill_inside=covered)
    maps = _maps(acc, width, height, plan, settings.maps)
    timer.add("pad", time.perf_counter() - t0)
    miss_texels = int((covered & ~hit).sum())
    timings = {k: round(v, 4) for k, v in timer.t.items()}
    timings["total"] = round(time.perf_counter() - start, 4)
    report = {
        "settings": settings.as_dict(),
        "timings_s": timings,
        "rays": int(counts["rays"]),
        "second_try_rays": int(2 * counts["second_try"]),
        "samples": int(counts["samples"]),
        "hit_fraction": counts["hits"] / counts["samples"],
        "coverage": float(covered.mean()),
        "misses": miss_texels,
        "ray_distance": distance,
        "ray_distance_source": distance_source,
        "high": {"vertices": len(high_mesh.vertices), "faces": len(high_mesh.faces)},
        "low": {"vertices": len(low.vertices), "faces": len(low.faces),
                "unwrapped": "unwrap_vmapping" in low.metadata},
        "maps": {},
        "warnings": _warnings(warn, counts, rasteriser, miss_texels, int(covered.sum())),
    }
    if "height" in maps:
        valid = plan[2]
        report["maps"]["height"] = {"min": float(maps["height"][valid].min()),
                                    "max": float(maps["height"][valid].max())}
    return BakeResult(maps=maps, low=low, tangents=frames, report=report, valid=plan[2], settings=settings)
