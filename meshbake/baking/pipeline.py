"""The bake pipeline: load -> unwrap -> tangents -> rasterise -> cast -> encode -> pad.

Contract
- ``bake(high, low, ...) -> BakeResult``; ``high``, ``low`` and ``cage`` are
  paths or trimesh meshes. Nothing is written until ``BakeResult.save``.
- Maps (``maps=``): the names in :data:`meshbake.maps.MAPS` ("normal"
  (tangent space), "object_normal", "height", "misses" (a debug mask of
  chart texels whose rays all missed), ...); each map's module says what it
  holds. ``BakeResult.maps`` holds them as float arrays, row 0 = top of the
  image: normal and object_normal (H, W, 3) unit vectors (normal in the
  OpenGL convention, +y = +B), height (H, W) in object units, misses (H, W)
  0/1. Options only some maps use (e.g. ``ao_rays``) name those maps; one
  given without its map is a warning.
- The options (``size``, ``samples``, ``maps``, ...) are keywords declared
  once in :mod:`meshbake.baking.options` (listed in ``bake.__doc__`` and
  ``inspect.signature(bake)``, checked by :mod:`meshbake.baking.settings`).
- Tangents (``tangents=``): "mikktspace" (default; what Blender, Unity and
  Unreal recompute, so the map decodes right there) or "lengyel"; the low is
  split where a vertex needs two frames (``tangent_space.split_tangent_space``);
  "file": a glTF low's own TANGENT, unsplit (also what the GLB carries).
  ``report["low"]``: ``method``, ``file_has_tangents``, ``tangents_replaced``
  (the low's TANGENT was there and another method's frames were baked and
  written) and ``tangents_differ`` (how many of its vertices differ by more
  than 1 degree or in handedness; then also a warning).
- The high's normal texture (``high_normal_texture=``, "use"): for the maps
  that need "shading" (normal, object_normal, bent_normal), prepared once
  (:mod:`meshbake.maps.shading`) before the bands are cast; ``report["high_normal_texture"]``
  is "used", "ignored" or "none" (present when such a map is baked).
  The tangent-space map is encoded in the frame viewers rebuild per pixel:
  N and T interpolated (not normalised), B = w * cross(N, T).
- Each band builds a :class:`meshbake.maps.samples.Samples` record of its hit
  samples and every requested map turns it into per-sample values, summed
  per texel here and finished in :mod:`meshbake.baking.finish`.
- The map is processed in bands of texel rows over a thread pool (one band
  per thread, each band's rays cast on that thread), so memory stays flat
  for large maps and numpy and Embree both keep every core busy.
- ``high`` may also be a prepared :class:`meshbake.baking.raycast.HighScene`
  (``meshbake.prepare_high``): its scene is reused, not rebuilt.
- ``bake(high, None, decimate=N)``: the low is ``high`` decimated to N
  triangles (``meshbake.remesh.decimate``) and unwrapped with xatlas;
  ``BakeResult.save`` then also writes it, with its UVs, as
  ``{stem}_low.obj`` (stem: HIGH's name without a trailing ``_high``).
- Stages in their own modules: settings in :mod:`meshbake.baking.settings`, the
  memory budget in :mod:`meshbake.baking.budget`, the inputs (loading, the
  low's UVs and frames, the textures read ahead) in :mod:`meshbake.baking.inputs`, the per-band work in
  :mod:`meshbake.baking.bands`; this module orchestrates them.
- Errors: ``UsageError`` for invalid options, ``InputError`` for bad files,
  ``MeshbakeError`` when the bake cannot succeed (for example no ray hits).
"""

from __future__ import annotations

import inspect
import os
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from meshbake.core import memory, validate
from meshbake.core.threads import close, default_threads, submit_all, wait_all
from meshbake.maps import MAPS, shading
from meshbake.mesh.interp import lookups_in_calling_thread
from meshbake.mesh.normals import bounding_diagonal
from meshbake.mesh.normals import ray_normals as low_ray_normals
from meshbake.mesh.raster import UVRasteriser

from .bands import Accumulator, BandBaker, Timer
from .budget import check_memory, estimate_bytes
from .inputs import check_low_source, load_inputs, prepare_low, read_textures_ahead, remap_cage, tangents_report
from .options import OPTIONS, options_doc
from .packing import pack_warnings, packing_report
from .raycast import HighScene
from .rays import RaySetup, auto_ray_distance
from .result import BakeResult
from .settings import make_settings

_BAND_SAMPLES = 1 << 17


def bake(high, low, *, cage=None, decimate=None, progress=None, qa_figures=False, **options) -> BakeResult:
    """Bake maps from ``high`` onto ``low`` (or onto ``high`` decimated); see the module contract.

    ``cage``: a mesh of LOW's topology the rays start on; ``decimate=N``: no low, bake onto ``high``
    decimated to N triangles; ``progress``: True for a bar on stderr, or a callable given ray counts.
    The options (:data:`meshbake.baking.options.OPTIONS`, each checked by its declaration):
    {options}
    """
    for h in high if isinstance(high, (list, tuple)) and high else [high]:
        validate.mesh_source("high", h, extra=(HighScene,))
    if low is not None:
        validate.mesh_source("low", low)
    auto_cage = isinstance(cage, str) and cage == "auto"  # built here (meshbake.baking.reach)
    if cage is not None and not auto_cage:
        validate.mesh_source("cage", cage)
    check_low_source(low, decimate, None if auto_cage else cage, options.get("unwrap", OPTIONS["unwrap"].default))
    settings = make_settings(**options)
    settings.records_qa = bool(settings.qa or qa_figures)  # the QA's per-texel records: --qa, or a batch
    check_memory(settings, high)
    start = time.perf_counter()
    timer, warn = Timer(), settings.unused_options() + pack_warnings(settings)
    high_mesh, low_mesh, cage_mesh = load_inputs(high, low, None if auto_cage else cage, timer, warn, progress)
    ahead = read_textures_ahead(high_mesh, settings)
    if low_mesh is None:
        from meshbake.remesh.decimate import decimate as decimate_mesh

        with timer.stage("decimate"):
            low_mesh = decimate_mesh(high_mesh, faces=decimate)
        decimated = low_mesh.metadata["decimate"]
        warn.extend(decimated.get("warnings", []))
    loaded_low = low_mesh
    low_mesh, vertex_map, frames = prepare_low(low_mesh, settings, timer)
    low_tangents = tangents_report(low_mesh, vertex_map, frames, settings, warn)
    tiles = _plan_tiles(settings, low_mesh, warn)  # before the scene: a refusal costs no casting
    from .compressed import warnings_for

    warn.extend(warnings_for(settings, settings.maps))
    if cage_mesh is not None:
        cage_mesh = remap_cage(cage_mesh, low_mesh, vertex_map)
    threads = settings.threads or default_threads()
    with timer.stage("scene"):
        scene = high if isinstance(high, HighScene) else HighScene.from_mesh(high_mesh)
        groups = _plan_groups(settings, scene, low_mesh, high_mesh, warn)
        if _needs_whole_scene(settings, groups):
            scene.commit()  # BVH now; otherwise built only if something casts into it
    normals = low_ray_normals(low_mesh, settings.ray_normals)
    with timer.stage("coincident"):
        coincident = _coincident(settings, scene, low_mesh, groups)
    with timer.stage("ray_distance"):
        distance, source, face_distance = _distances(settings, scene, low_mesh, normals, cage_mesh, groups,
                                                     coincident, threads)
        base = distance
        vertex_distance, made_cage, rule = None, None, None
        if source != "coincident" and face_distance is None and cage_mesh is None and \
                (auto_cage or settings.ray_distance is None):
            vertex_distance, made_cage, rule = _detail_reach(high_mesh, low_mesh, normals, distance, auto_cage,
                                                             threads)
        if auto_cage and face_distance is not None:  # bake groups: each group's high over its own low faces
            made_cage, face_distance = _group_cage(high_mesh, low_mesh, normals, groups, face_distance, threads), None
        if made_cage is not None:
            cage_mesh, vertex_distance = made_cage, None
            distance, source = _ray_distance(settings, scene, low_mesh, normals, cage_mesh, threads)[0], "auto cage"
        elif vertex_distance is not None:
            distance = float(vertex_distance.max())
    if cage_mesh is not None and settings.skew not in ("auto", "off"):
        warn.append(f"{settings.skew}: the skew map has no effect with a cage (the cage gives the directions)")
    skew = None if cage_mesh is not None else _plan_skew(settings, low_mesh, normals, base)
    extra = None
    if any("frame" in MAPS[m].needs for m in settings.maps):
        # When the ray normals are the vertex normals (smooth meshes), interpolate them once.
        same = np.array_equal(normals, np.asarray(low_mesh.vertex_normals))
        extra = {"T": frames[:, :3]} if same else {"N": low_mesh.vertex_normals, "T": frames[:, :3]}
    # The maps' own preparations (their textures, read ahead since the load): here, before any band is cast
    if ahead is not None:
        ahead.help()  # what no read-ahead thread has started yet: read here, not waited for
    prepared = {m: MAPS[m].prepare(high_mesh, settings, warn) for m in settings.maps if MAPS[m].prepare}
    if any("shading" in MAPS[m].needs for m in settings.maps):  # the high's normal texture, once
        prepared[shading.KEY] = shading.prepare(high_mesh, settings, warn)
    rays = RaySetup(low_mesh, normals, distance if face_distance is None else face_distance, cage_mesh, extra,
                    coincident=coincident, vertex_distance=vertex_distance,
                    skew=skew)
    result = _bake_tiles(tiles, scene, low_mesh, frames, rays, settings, timer, progress, groups, threads,
                         dict(warn=warn, start=start, distance=distance, distance_source=source, high_mesh=high_mesh,
                              prepared=prepared))
    highs = list(high) if isinstance(high, (list, tuple)) else [getattr(high, "path", high)]
    result.report["low"]["stem"] = _stem(low) if low is not None else _stem(highs[0], "_high")
    result.report["low"].update(low_tangents)
    result.report["coincident_faces"] = 0.0 if coincident is None else coincident.fraction
    result.report["ray_distance_rule"] = rule or _DISTANCE_RULES[source]
    result.report["skew"] = _skew_report(settings, skew, cage_mesh, base)
    result.report["packing"] = packing_report(settings)
    if settings.preset is not None:
        result.report["preset"] = settings.preset_report()
    if made_cage is not None:
        from .reach import cage_for_file

        result.cage = cage_for_file(made_cage, loaded_low, vertex_map, low_mesh.metadata.get("unwrap_vmapping"))
    if low is None:
        result.report["low"]["decimated"] = decimated
    result.inputs = tuple(p for p in (*highs, low, None if auto_cage else cage) if isinstance(p, (str, os.PathLike)))
    result.report["high"]["files"] = [os.path.abspath(p) for p in highs if isinstance(p, (str, os.PathLike))]
    memory.keep_freed_memory()  # from the process's next bake on: a one-shot bake keeps glibc's defaults
    return result


bake.__doc__ = bake.__doc__.replace("    {options}", options_doc())
bake.__signature__ = inspect.Signature(
    [inspect.Parameter(n, inspect.Parameter.POSITIONAL_OR_KEYWORD) for n in ("high", "low")]
    + [inspect.Parameter(n, inspect.Parameter.KEYWORD_ONLY, default=None) for n in ("cage", "decimate", "progress")]
    + [inspect.Parameter(n, inspect.Parameter.KEYWORD_ONLY, default=o.default) for n, o in OPTIONS.items()])


def _bake_tiles(tiles, scene, low_mesh, frames, rays, settings, timer, progress, groups, threads, info):
    """The finished BakeResult: one map set, or one per UDIM tile (its UVs moved into the unit square)."""
    from meshbake.mesh.udim import combine, offset

    from .finish import finish

    uv, faces = np.asarray(low_mesh.visual.uv, dtype=np.float64), low_mesh.faces
    if tiles.wrap:  # UVs that repeat: each face wrapped into [0, 1]
        from meshbake.mesh.udim import wrapped

        uv, faces = wrapped(uv, faces)
    results, group_counts = {}, {}
    for tile in tiles.tiles or [None]:
        tile_uv = uv if tile is None else uv - np.asarray(offset(tile), dtype=np.float64)
        rasteriser, baker = _cast_map((tile_uv, faces), scene, low_mesh, frames, rays, settings, timer, progress,
                                      groups, threads, info["prepared"])
        results[tile] = finish(baker.acc, baker, rasteriser, settings, low_mesh, frames, timer, list(info["warn"]),
                               info["start"], distance=info["distance"], distance_source=info["distance_source"],
                               high_mesh=info["high_mesh"], prepared=info["prepared"])
        for g, c in baker.counts["groups"].items():
            total = group_counts.setdefault(g, dict.fromkeys(c, 0))
            total.update({k: total[k] + v for k, v in c.items()})
    result = combine(results) if tiles.tiles else results[None]
    if settings.qa:  # the rendered error and the sheet (meshbake.baking.qa)
        from . import qa

        with timer.stage("qa"):
            qa.run(result, info["high_mesh"])
    if tiles.tiles:
        result.report["udim"]["reason"] = tiles.reason
    if groups.grouped:
        from .groups import report_groups

        result.report["groups"] = report_groups(groups, group_counts, info["distance"])
    result.report["timings_s"] = timer.report(info["start"])  # every tile's stages, up to now
    return result


def _cast_map(uv, scene, low_mesh, frames, rays, settings, timer, progress, groups, threads, prepared=None):
    """Rasterise ``uv`` ((uv, faces) of the low's faces) and cast every band of the map over the thread pool:
    (rasteriser, baker)."""
    width, height = settings.size
    rasteriser = UVRasteriser(*uv, width, height, settings.samples)
    acc = Accumulator(width, height, settings.maps)
    baker = BandBaker(scene, low_mesh, frames, rays, rasteriser, settings, acc, timer, progress, groups, prepared)
    bands = rasteriser.band_rows(_band_samples(settings))
    bar = _progress_bar(progress, rasteriser)
    if bar is not None:
        baker.progress = bar.update
    pool = ThreadPoolExecutor(max_workers=threads)
    try:  # the bands split the work: each texture lookup runs in its band's thread (mesh.interp)
        with timer.parallel(), lookups_in_calling_thread():
            wait_all(submit_all(pool, baker.run, bands))  # wakes for Ctrl-C / SIGTERM
    finally:  # on Ctrl-C / SIGTERM, bands not yet started are dropped, not run to the end
        close(pool)
        if bar is not None:
            bar.close()
    return rasteriser, baker


def _plan_tiles(settings, low_mesh, warn):
    """The udim.Plan of the low's UVs (tiles [] for one map); refuses what cannot fit in memory."""
    from meshbake.mesh import udim

    plan = udim.plan(low_mesh.visual.uv, low_mesh.faces, settings.udim, low_mesh.metadata.get("name", "low mesh"))
    warn.extend(plan.warnings)
    tiles = plan.tiles
    if len(tiles) > 1:
        w, h = settings.size
        finished = w * h * sum(4 * MAPS[m].channels + 2 for m in settings.maps)  # float maps + encoding
        udim.check_memory(finished, tiles, settings.size, memory.available_bytes() - estimate_bytes(settings))
    return plan


def _band_samples(settings) -> int:
    """Samples per band: fewer when maps cast rays of their own, so bands stay short and balance the threads."""
    own = sum(MAPS[m].rays(settings) for m in settings.maps if MAPS[m].rays is not None) / settings.samples
    return max(1024, int(_BAND_SAMPLES / (1 + own / 8)))


def _stem(source, suffix="_low"):
    from .output import stem_of

    return stem_of(source, suffix) if isinstance(source, (str, bytes)) or hasattr(source, "__fspath__") else None


def _progress_bar(progress, rasteriser):
    """A tqdm bar on stderr when ``progress`` is True (callables are used as they are)."""
    if progress is not True:
        return None
    from tqdm import tqdm

    total = rasteriser.estimated_samples()
    return tqdm(total=total, unit="ray", unit_scale=True, desc="casting rays", leave=False,
                dynamic_ncols=True)


def _plan_groups(settings, scene, low_mesh, high_mesh, warn):
    """The bake groups, each with its scene (meshbake.baking.groups)."""
    from .groups import group_scenes, plan_groups

    groups, notes = plan_groups(low_mesh, high_mesh, settings.match)
    warn.extend(notes)
    groups.scenes = group_scenes(scene, groups)
    return groups


def _needs_whole_scene(settings, groups) -> bool:
    own_rays = any(MAPS[m].rays is not None for m in settings.maps)
    whole = any(f is None for f in groups.high_faces)
    return whole or not groups.grouped or (own_rays and settings.ao_occluders == "all")


def _group_distances(settings, groups, cage_mesh, low_mesh, normals, threads):
    """Per-low-face auto ray distance, each group's own (None when one distance serves all)."""
    if not groups.grouped or cage_mesh is not None or settings.ray_distance is not None:
        return None
    from .groups import group_distances

    per_face, groups.distances = group_distances(groups, groups.scenes, low_mesh, normals, threads)
    return per_face


def _coincident(settings, scene, low_mesh, groups):
    """The low faces that are the high's own triangles (meshbake.baking.coincident), or None."""
    if settings.reproject == "off":
        return None
    from .coincident import match_faces

    found = match_faces(low_mesh.vertices, low_mesh.faces, scene.vertices, scene.faces)
    if found is not None and groups.grouped:
        found.restrict(groups)
    return found if found is not None and found.fraction > 0 else None


def _distances(settings, scene, low_mesh, normals, cage_mesh, groups, coincident, threads):
    """(ray distance, its source, per-face distances or None)."""
    if coincident is not None and coincident.fraction == 1.0:  # no ray is cast: the distance is not used
        return settings.ray_distance or 1e-3 * bounding_diagonal(low_mesh.vertices), "coincident", None
    face_distance = _group_distances(settings, groups, cage_mesh, low_mesh, normals, threads)
    if face_distance is not None:
        return float(max(groups.distances)), "auto", face_distance
    return (*_ray_distance(settings, scene, low_mesh, normals, cage_mesh, threads), None)


_DISTANCE_RULES = {"user": "given", "cage": "the largest cage-to-low distance; each ray runs from the cage "
                   "to as far past the low", "auto": "1.5 x p99 of the low's probe distances to the high",
                   "auto cage": "an automatic cage: the low pushed along its averaged normals by 1.25 x the "
                   "farthest high point around each vertex", "coincident": "no ray cast: every low face is one of "
                   "the high's own triangles (re-projection)"}


def _detail_reach(high_mesh, low_mesh, normals, base, auto_cage, threads):
    """(per-vertex ray distance or None, the automatic cage or None, the rule reported)."""
    from . import reach

    far = reach.vertex_reach(high_mesh, low_mesh, threads)
    if auto_cage:
        return None, reach.auto_cage(low_mesh, normals, far, base), None
    d = reach.vertex_distances(base, far)
    return d, None, None if d is None else reach.RULE


def _group_cage(high_mesh, low_mesh, normals, groups, face_distance, threads):
    """The automatic cage of a grouped bake: each group's reach and auto distance around each vertex."""
    from . import reach

    far = reach.group_reach(high_mesh, low_mesh, groups.low_group, groups.high_faces, threads)
    return reach.auto_cage(low_mesh, normals, far, reach.vertex_base(low_mesh, face_distance))


def _plan_skew(settings, low_mesh, normals, band):
    from .skew import plan_skew

    return plan_skew(low_mesh, normals, settings.skew, band, settings.size)


def _skew_report(settings, skew, cage_mesh, band) -> dict:
    if skew is None:
        why = ("a cage gives the directions" if cage_mesh is not None else
               "off" if settings.skew == "off" else "no hard edges on the low")
        return {"mode": settings.skew, "applied": False, "reason": why}
    return {"mode": settings.skew, "applied": True, "band": band,
            "rule": "painted map" if skew.segments is None else
            "averaged normal at hard edges, face normal from one band in (smoothstep)"}


def _ray_distance(settings, scene, low_mesh, normals, cage_mesh, threads):
    if cage_mesh is not None:
        span = np.linalg.norm(np.asarray(cage_mesh.vertices) - np.asarray(low_mesh.vertices), axis=1)
        return float(max(span.max(), 1e-9)), "cage"
    if settings.ray_distance is not None:
        return float(settings.ray_distance), "user"
    d, _ = auto_ray_distance(scene, low_mesh, normals, threads=threads)
    return d, "auto"
