"""From per-texel sums to finished maps and the bake report.

Contract
- A texel's value combines its samples whose rays hit, as its map declares
  (``MapSpec.combine``: the mean, the normalised mean of vectors, or the
  majority label chosen per band in the pipeline); a chart
  texel (covered by a UV triangle) whose rays all missed is a miss, filled
  from the nearest hit texel; texels outside the charts are padded from the
  nearest hit texel up to ``padding`` texels away (every one of them with
  ``padding="fill"``: the map holds no background, mip-safe); the rest is the map's
  background ((0, 0, 1) for the tangent-space map, (0, 0, 0) (mid grey) for
  object space, height 0, ...). Before padding, the maps :func:`meshbake.baking.denoise.chosen`
  picks (``--denoise``) are denoised chart by chart (:mod:`meshbake.baking.denoise`).
- The report's keys: settings, timings_s (wall seconds per stage, adding up to total; bands.Timer), rays,
  hit_fraction (hit samples / covered samples), coverage (chart texels /
  all texels), misses (chart texels with no hit), ray_distance (and its
  source), map_rays (rays the maps cast themselves, per map), maps (per map
  its file once saved, and its own entry: min/max for height, ...), denoise ({map: seconds} of
  the maps denoised, present when ao, bent_normal or thickness is baked),
  mesh counts and warnings; qa (with ``qa=True``, or in a batch: :func:`meshbake.baking.qa.figures`, also ``BakeResult.qa["figures"]``,
  the same dict, with its images in ``BakeResult.qa["images"]``); high_normal_texture (meshbake.maps.shading) when a map reads it.
"""

from __future__ import annotations

import time

import numpy as np

from meshbake.core.errors import MeshbakeError
from meshbake.core.threads import default_threads, each
from meshbake.maps import MAPS

from .denoise import chosen, face_charts
from .options import OPTIONS, padding_texels
from .pad import apply_padding, padding_plan
from .qa import figures as qa_figures_of

_BAND = 1 << 20  # texels combined per step: contiguous rows, small temporaries at 8192^2


def _combined(spec, sums, share):
    """(texels, channels) values of one map: its samples combined on hit texels, background elsewhere.

    In place in ``sums`` (the map's accumulator, not read again): at 4096^2 a fresh copy is hundreds of
    megabytes of page faults. Band by band over contiguous texels, row-major, no masks: a texel without
    hits has zero sums, so its combined value is 0 and the background is added where the divisor says
    "none". ``share``: the means' 1 / hits per band, made once for the maps of a bake (:func:`_mean_share`).
    """
    background = np.broadcast_to(np.asarray(spec.background, dtype=sums.dtype), sums.shape[1:])
    for s in range(0, len(sums), _BAND):
        sl = slice(s, s + _BAND)
        x = sums[sl]
        if spec.combine == "normalised":
            length = np.sqrt(np.einsum("ij,ij->i", x, x))
            empty = ~(length > 1e-30)  # no hit (or vectors that cancel): the background
            x /= np.where(empty, 1.0, length)[:, None]
        elif spec.combine == "majority":  # the winning label, chosen per band (background where none)
            empty = False
        else:  # mean
            inverse, empty = share[(s, sums.dtype)]
            x *= inverse[:, None]
        for c in np.flatnonzero(background):
            x[:, c] += background[c] * empty
        for c in spec.fixed:  # never summed: the background's value, hit or not
            x[:, c] = background[c]
    return sums


def _maps(acc, width, height, plan, names, denoised=(), charts=None, threads=1):
    """{name: finished map}: combined, the ``denoised`` ones filtered chart by chart, padded; and
    {name: seconds denoising}. Each map's combining and padding touch only its own arrays (numpy releases
    the GIL in them): with several maps they run on up to ``threads`` threads."""
    out, pad = {}, []
    for name in names:
        if MAPS[name].combine == "mask":  # the misses map: chart texels with no hit, not padded
            out[name] = ((acc.covered > 0) & (acc.hits == 0)).reshape(height, width).astype(np.float32)
        else:
            pad.append(name)
    share = _mean_share(acc, pad)

    def combined(name):
        spec = MAPS[name]
        shape = (height, width) if spec.channels == 1 else (height, width, spec.channels)
        out[name] = _combined(spec, acc.sums[name], share).reshape(shape)
        if name not in denoised:
            apply_padding(out[name], plan, in_place=True)

    each(combined, pad, threads)
    seconds = {}
    if denoised:
        from .denoise import denoise_maps

        chart = np.where(acc.face >= 0, charts[np.maximum(acc.face, 0)], -1).reshape(height, width)
        seconds = denoise_maps(out, chart, (acc.hits > 0).reshape(height, width), denoised)
        for name in denoised:
            apply_padding(out[name], plan, in_place=True)
    return {name: out[name] for name in names}, seconds


def _mean_share(acc, names) -> dict:
    """The means' 1 / hits (and "no hit") per band of texels, for each accumulator dtype the maps use: made
    before the maps are combined on threads, which then only read it."""
    share = {}
    for dtype in {acc.sums[n].dtype for n in names if MAPS[n].combine == "mean"}:
        for s in range(0, len(acc.hits), _BAND):
            sl = slice(s, s + _BAND)
            share[(s, dtype)] = ((1.0 / np.maximum(acc.hits[sl], 1)).astype(dtype), acc.hits[sl] == 0)
    return share


LOW_COVERAGE = 0.10  # below this fraction of the map's texels inside charts, the bake warns


def _warnings(warn, counts, rasteriser, miss_texels, chart_texels, all_texels):
    if chart_texels < LOW_COVERAGE * all_texels:
        warn.append(f"low UV coverage: the charts cover {100.0 * chart_texels / all_texels:.1f}% of the map's "
                    f"texels ({chart_texels} of {all_texels}); most of the map is padding or background "
                    "(scale the UVs up, or bake a smaller --size)")
    if rasteriser.degenerate_faces:
        warn.append(f"{rasteriser.degenerate_faces} low faces have zero UV area and were not baked")
    if counts["overlap"]:
        faces = ", ".join(map(str, counts["overlap_faces"]))
        warn.append(f"overlapping UVs: {counts['overlap']} of {counts['samples']} samples "
                    f"({counts['overlap_texels']} texels) are covered by more than one face (the later face "
                    f"wins); faces involved include {faces}")
    if miss_texels:
        pct = 100.0 * miss_texels / max(chart_texels, 1)
        warn.append(f"{miss_texels} chart texels ({pct:.2f}%) had no ray hit and were filled from "
                    "their neighbours; check the ray distance or use a cage (write the 'misses' map to see them)")
    return warn


def finish(acc, baker, rasteriser, settings, low, frames, timer, warn, start, *, distance,
           distance_source, high_mesh, prepared=None):
    from .material import material_entry
    from .result import BakeResult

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
    reach = padding_texels(settings.padding)  # None: fill, every empty texel (chessboard distance < max(w, h))
    plan = padding_plan(hit, max(width, height) if reach is None else reach, fill_inside=covered)
    denoised = chosen(settings)
    charts = face_charts(low.visual.uv, low.faces, low.vertices) if denoised else None
    maps, denoise_s = _maps(acc, width, height, plan, settings.maps, denoised, charts,
                            settings.threads or default_threads())
    if denoised:
        timer.add("denoise", sum(denoise_s.values()))
    timer.add("pad", time.perf_counter() - t0 - sum(denoise_s.values()))
    miss_texels = int((covered & ~hit).sum())
    records = getattr(settings, "records_qa", True)
    qa_figures, qa_images = qa_figures_of(acc, low, settings.size) if records else (None, {})
    timings = timer.report(start)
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
        "map_rays": {k: int(v) for k, v in counts.get("map_rays", {}).items()},
        "high": {"vertices": len(high_mesh.vertices), "faces": len(high_mesh.faces)},
        "low": {"vertices": len(low.vertices), "faces": len(low.faces),
                "unwrapped": "unwrap_vmapping" in low.metadata},
        "maps": {},
        "material": material_entry(settings, high_mesh),
        **({"qa": qa_figures} if qa_figures is not None else {}),
        "warnings": _warnings(warn, counts, rasteriser, miss_texels, int(covered.sum()), covered.size),
    }
    if any(m in OPTIONS["denoise"].maps for m in settings.maps):
        report["denoise"] = denoise_s  # {map: seconds} of the maps denoised ({} for none)
    if "shading" in (prepared or {}):  # the high's normal texture (meshbake.maps.shading)
        report["high_normal_texture"] = prepared["shading"].status
    for name, values in maps.items():
        spec = MAPS[name]
        if spec.report is not None:
            state = () if spec.prepare is None else ((prepared or {}).get(name),)
            report["maps"][name] = spec.report(values, plan[2], *state)
    return BakeResult(maps=maps, low=low, tangents=frames, report=report, valid=plan[2], settings=settings,
                      qa={} if qa_figures is None else {"figures": qa_figures, "images": qa_images})
