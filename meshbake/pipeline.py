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
  0/1. Options only some maps use (``**map_options``, e.g. ``ao_rays``) are
  declared by those maps; one given without its map is a warning.
- Tangents (``tangents=``): "mikktspace" (default; what Blender, Unity and
  Unreal recompute, so the map decodes right there) or "lengyel"; the low is
  split where a vertex needs two frames (``tangent_space.split_tangent_space``).
  The tangent-space map is encoded in the frame viewers rebuild per pixel:
  N and T interpolated (not normalised), B = w * cross(N, T).
- Each band builds a :class:`meshbake.maps.samples.Samples` record of its hit
  samples and every requested map turns it into per-sample values, summed
  per texel here and finished in :mod:`meshbake.finish`.
- The map is processed in bands of texel rows over a thread pool (one band
  per thread, each band's rays cast on that thread), so memory stays flat
  for large maps and numpy and Embree both keep every core busy.
- ``high`` may also be a prepared :class:`meshbake.raycast.HighScene`
  (``meshbake.prepare_high``): its scene is reused, not rebuilt.
- ``bake(high, None, decimate=N)``: the low is ``high`` decimated to N
  triangles (``meshbake.decimate``) and unwrapped with xatlas;
  ``BakeResult.save`` then also writes it, with its UVs, as
  ``{stem}_low.obj`` (stem: HIGH's name without a trailing ``_high``).
- Errors: ``UsageError`` for invalid options, ``InputError`` for bad files,
  ``MeshbakeError`` when the bake cannot succeed (for example no ray hits).
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from . import memory, validate
from .encode import check_convention
from .errors import InputError, MeshbakeError, UsageError
from .groups import MATCH_MODES, OCCLUDER_MODES, ungrouped
from .udim import UDIM_MODES
from .load import load_mesh
from .maps import MAPS, OPTIONS, option_maps
from .maps.samples import Samples
from .maps.vote import majority
from .raster import VALID_SAMPLES, UVRasteriser
from .raycast import HighScene, default_threads
from .rays import RAY_NORMAL_MODES, RaySetup, auto_ray_distance, heights
from .rays import ray_normals as low_ray_normals  # bake() has a ray_normals option
from .tangent_space import METHODS as TANGENT_METHODS
from .tangent_space import split_tangent_space
from .uv_unwrap import UNWRAP_MODES, has_uvs, needs_unwrap, unwrap

MAP_NAMES = tuple(MAPS)  # kept for callers; the registry itself is meshbake.maps.MAPS
MAX_SIZE = 16384
_BAND_SAMPLES = 1 << 17


@dataclass
class BakeSettings:
    size: tuple = (1024, 1024)
    samples: int = 4
    maps: tuple = ("normal", "object_normal")
    ray_distance: float | None = None
    padding: int = 16
    normal_convention: str = "opengl"
    bit_depth: int = 8
    unwrap: str = "auto"
    threads: int | None = None
    ray_normals: str = "averaged"
    keep_backfaces: bool = False
    unwrap_timeout: float = 300.0
    match: str = "auto"  # bake groups: auto, by-name, off, fallback-all (meshbake.groups)
    ao_occluders: str = "all"  # what ao/thickness rays meet: the whole high or the sample's group
    udim: str = "auto"  # UDIM tiles: auto (when UVs leave [0, 1]) or off (meshbake.udim)
    tangents: str = "mikktspace"
    format: str = "png"  # "exr": float maps as 32-bit OpenEXR (meshbake.exr)
    map_options: dict = field(default_factory=dict)  # {option: value} given for the maps' own options

    def option(self, name: str):
        """A map option's value: as given, else its default (None = worked out at bake time)."""
        return self.map_options.get(name, OPTIONS[name].default)

    def as_dict(self) -> dict:
        """Flat options (the keyword arguments of ``bake``), map options only for the maps asked for."""
        d = dict(self.__dict__)
        d["size"] = list(self.size)
        d["maps"] = list(self.maps)
        del d["map_options"]
        d.update({k: v for k, v in self.map_options.items() if set(option_maps(k)) & set(self.maps)})
        return d

    def unused_options(self) -> list:
        """Warnings for map options given without any map that uses them."""
        out = []
        for name in self.map_options:
            users = option_maps(name)
            if not set(users) & set(self.maps):
                out.append(f"{OPTIONS[name].flag} has no effect without --maps "
                           + " or ".join(m.replace("_", "-") for m in users))
        return out


MAX_PADDING = 1024
MAX_THREADS = 256
MAX_UNWRAP_TIMEOUT = 86400.0
FORMATS = ("png", "exr")


def parse_size(size) -> tuple:
    """N, (W, H), "N" or "WxH" -> (W, H), validated."""
    if isinstance(size, str):
        parts = size.lower().split("x")
        try:
            vals = [int(p) for p in parts]
        except ValueError:
            raise UsageError(f"--size: expected N or WxH, got {size!r}") from None
        size = vals[0] if len(vals) == 1 else tuple(vals)
    if isinstance(size, (int, np.integer)) and not isinstance(size, bool):
        size = (size, size)
    if not isinstance(size, (tuple, list)) or len(size) != 2:
        raise UsageError(f"size: expected N or WxH, got {size!r}")
    w, h = (validate.integer("size", s) for s in size)
    if not (0 < w <= MAX_SIZE and 0 < h <= MAX_SIZE):
        raise UsageError(f"size {w}x{h} out of range: each side must be 1 to {MAX_SIZE}")
    return w, h


def normalise_maps(maps) -> tuple:
    if isinstance(maps, str):
        maps = [m for m in maps.split(",") if m.strip()]
    if not isinstance(maps, (list, tuple)) or not all(isinstance(m, str) for m in maps):
        raise UsageError(f"maps must be a comma list or a list of map names, got {maps!r}")
    out = []
    for m in maps:
        key = m.strip().replace("-", "_")
        if key not in MAPS:
            raise UsageError(f"unknown map {m!r} (choose from {', '.join(s.cli_name for s in MAPS.values())})")
        if key not in out:
            out.append(key)
    if not out:
        raise UsageError("no maps asked for")
    return tuple(out)


def check_map_options(options: dict) -> dict:
    """{name: validated value} of map options; UsageError for unknown names and invalid values."""
    out = {}
    for name, value in options.items():
        if name not in OPTIONS:
            raise UsageError(f"unknown option {name!r}")
        value = OPTIONS[name].validate(value)
        if value is not None:
            out[name] = value
    return out


def make_settings(**kw) -> BakeSettings:
    extra = {k: kw.pop(k) for k in list(kw) if k in OPTIONS}
    s = BakeSettings(**kw)
    s.map_options = {**check_map_options(s.map_options), **check_map_options(extra)}
    s.size = parse_size(s.size)
    s.maps = normalise_maps(s.maps)
    s.samples = validate.integer("samples", s.samples)
    if s.samples not in VALID_SAMPLES:
        raise UsageError(f"samples must be one of {', '.join(map(str, VALID_SAMPLES))}, got {s.samples}")
    s.bit_depth = validate.integer("bit depth", s.bit_depth)
    if s.bit_depth not in (8, 16):
        raise UsageError(f"bit depth must be 8 or 16, got {s.bit_depth}")
    s.padding = validate.integer("padding", s.padding, 0, MAX_PADDING)
    validate.choice("unwrap", s.unwrap, UNWRAP_MODES)
    validate.choice("ray normals", s.ray_normals, RAY_NORMAL_MODES)
    validate.choice("match", s.match, MATCH_MODES)
    validate.choice("ao occluders", s.ao_occluders, OCCLUDER_MODES)
    validate.choice("udim", s.udim, UDIM_MODES)
    validate.choice("tangents", s.tangents, TANGENT_METHODS)
    if s.ray_distance is not None:
        s.ray_distance = validate.number("ray distance", s.ray_distance, hi=validate.LIMIT, positive=True)
    if s.threads is not None:
        s.threads = validate.integer("threads", s.threads, 1, MAX_THREADS)
    if not isinstance(s.keep_backfaces, bool):
        raise UsageError(f"keep_backfaces must be True or False, got {s.keep_backfaces!r}")
    s.unwrap_timeout = validate.number("unwrap timeout", s.unwrap_timeout, hi=MAX_UNWRAP_TIMEOUT, positive=True)
    validate.choice("format", s.format, FORMATS)
    if s.format == "exr":
        from .exr import require

        require()  # before any work: a one-line error telling how to install it
    try:
        check_convention(s.normal_convention)
    except (ValueError, TypeError) as exc:
        raise UsageError(str(exc)) from None
    return s


@dataclass
class BakeResult:
    maps: dict
    low: object  # trimesh.Trimesh with UVs (split where handedness changes)
    tangents: np.ndarray  # (V, 4) TANGENT of ``low``
    report: dict
    valid: np.ndarray  # (H, W) texels holding baked (or padded) data
    settings: BakeSettings = field(default_factory=BakeSettings)
    inputs: tuple = ()  # the input file paths, which save() never overwrites
    tiles: dict = field(default_factory=dict)  # UDIM: {tile: BakeResult}, this result the first's

    def save(self, out_dir, stem: str | None = None) -> dict:
        """Write the maps, the GLB and the report into ``out_dir`` (and a decimated low); returns {name: path}."""
        from .output import save_result

        if stem is None:
            stem = self.report["low"].get("stem") or "bake"
        if "decimated" not in self.report["low"]:
            return save_result(self, out_dir, stem)
        # The low was made here (decimate=N): the user needs it with the maps.
        from pathlib import Path

        from .export import write_mesh
        from .output import output_stem
        from .paths import check_outputs

        low_path = Path(out_dir) / f"{output_stem(stem)}_low.obj"
        check_outputs([low_path], self.inputs)
        self.report["low"]["file"] = low_path.name
        files = save_result(self, out_dir, stem)
        return {"low": write_mesh(low_path, self.low), **files}


class _Accumulator:
    """Per-texel sums over the samples of each texel (bands write disjoint rows).

    ``sums[name]`` is (texels, channels) for every requested map that samples.
    """

    def __init__(self, width, height, maps):
        n = width * height
        self.width = width
        self.covered = np.zeros(n, dtype=np.int32)
        self.hits = np.zeros(n, dtype=np.int32)
        self.sums = {name: np.zeros((n, MAPS[name].channels), dtype=MAPS[name].accumulate)
                     for name in maps if MAPS[name].sample is not None}
        for name in maps:
            if MAPS[name].combine == "majority":
                self.sums[name][:] = -1

    def add(self, row0, row1, texel, hit, values):
        """``values``: {map: (channels, hits) per hit sample} of texels in rows [row0, row1)."""
        base = row0 * self.width
        count = (row1 - row0) * self.width
        local = texel - base
        sl = slice(base, base + count)
        self.covered[sl] += np.bincount(local, minlength=count).astype(np.int32)
        lh = local[hit]
        self.hits[sl] += np.bincount(lh, minlength=count).astype(np.int32)
        for name, val in values.items():
            acc = self.sums[name]
            if MAPS[name].combine == "majority":  # all of a texel's samples are in its band
                texels, labels = majority(lh, val[0])
                acc[base + texels, 0] = labels
                continue
            for k in range(acc.shape[1]):
                acc[sl, k] += np.bincount(lh, weights=val[k], minlength=count)


class _Timer:
    def __init__(self):
        self.t = {}

    def add(self, name, seconds):
        self.t[name] = self.t.get(name, 0.0) + seconds

    @contextlib.contextmanager
    def stage(self, name):
        start = time.perf_counter()
        try:
            yield
        finally:
            self.add(name, time.perf_counter() - start)


def _prepare_low(low, settings, timer):
    if needs_unwrap(low, settings.unwrap):
        with timer.stage("unwrap"):
            try:
                low = unwrap(low, size=settings.size, padding=settings.padding, timeout=settings.unwrap_timeout)
            except MeshbakeError as exc:  # name the file: xatlas's own message cannot
                raise type(exc)(f"{low.metadata.get('name', 'low mesh')}: {exc}") from None
    elif not has_uvs(low):
        name = low.metadata.get("name", "low mesh")
        raise InputError(f"{name}: has no UVs and unwrap is 'never' (add UVs, or use --unwrap auto)")
    timer.t.setdefault("unwrap", 0.0)
    with timer.stage("tangents"):
        return split_tangent_space(low, settings.tangents)


class _BandBaker:
    """Everything one band needs; ``run`` is called concurrently on disjoint bands."""

    def __init__(self, scene, low, frames, rays, rasteriser, settings, acc, timer, progress, groups=None,
                 prepared=None):
        self.progress = progress if callable(progress) else None
        faces = np.asarray(low.faces)
        self.scene, self.rays, self.rasteriser = scene, rays, rasteriser
        self.groups, self.scenes = groups or ungrouped(len(faces)), getattr(groups, "scenes", None) or [scene]
        # AO and thickness rays meet the whole high unless --ao-occluders group.
        self.occluders = self.scenes if settings.ao_occluders == "group" else [scene] * len(self.scenes)
        self.settings, self.acc, self.timer = settings, acc, timer
        self.prepared = prepared or {}
        # After the split every vertex of a (non-degenerate) face has the face's handedness.
        self.face_w = np.where(frames[faces, 3].sum(axis=1) < 0, -1.0, 1.0).astype(np.float32)
        self.specs = [MAPS[m] for m in settings.maps if MAPS[m].sample is not None]
        self.needs = set().union(*(spec.needs for spec in self.specs))
        self.counts = {"rays": 0, "second_try": 0, "hits": 0, "samples": 0, "overlap": 0, "map_rays": {},
                       "groups": {}}
        self._lock = threading.Lock()  # bands finish on several threads; += is not atomic

    def run(self, band):
        row0, row1 = band
        t0 = time.perf_counter()
        rec = self.rasteriser.band(row0, row1)
        t1 = time.perf_counter()
        texels, hits, values, cast_s = [], [], [], 0.0
        for g, idx in self.groups.split(rec.face):  # one part of the band per bake group
            if g < 0:
                continue  # a low part left as background: not covered
            pick = (lambda x: x) if idx is None else (lambda x, i=idx: x[..., i])
            texel, hit, vals, dt = self._run_group(g, rec, pick)
            hits.append(hit + sum(len(t) for t in texels))
            texels.append(texel)
            values.append(vals)
            cast_s += dt
        texel = texels[0] if len(texels) == 1 else np.concatenate(texels or [rec.texel[:0]])
        hit = hits[0] if len(hits) == 1 else np.concatenate(hits or [np.zeros(0, np.int64)])
        merged = values[0] if len(values) == 1 else {
            k: np.concatenate([v[k] for v in values if k in v], axis=-1) for k in set().union(*values)}
        self.acc.add(row0, row1, texel, hit, merged)
        t3 = time.perf_counter()
        with self._lock:
            self.timer.add("rasterise", t1 - t0)
            self.timer.add("cast", cast_s)
            self.timer.add("encode", t3 - t1 - cast_s)
            self.counts["samples"] += len(rec)
            self.counts["overlap"] += rec.stats.get("overlapping_samples", 0)
            if self.progress is not None:
                self.progress(len(rec))

    def _run_group(self, g, rec, pick):
        """(texels, indices of hit samples, {map: values}, seconds casting) of one group's samples."""
        t1 = time.perf_counter()
        scene, keep = self.scenes[g], self.settings.keep_backfaces
        low_face = pick(rec.face)
        a = self.rays.rays(low_face, pick(rec.bary.T).T)
        p, n, origins, directions = a["p"], a["n"], a["origin"], a["direction"]
        hits = scene.intersect(origins.T, directions.T, a["tmax"], keep_backfaces=keep, threads=1)
        face, bary = hits.face, hits.bary
        want_height = "height" in self.needs
        h = heights(p, n, origins, directions, hits.t) if want_height else None
        miss = np.flatnonzero(face < 0)
        if len(miss):
            f2, b2, h2 = self.rays.second_try(scene, p[:, miss], n[:, miss], keep, threads=1)
            face, bary = face.copy(), np.array(bary)
            face[miss], bary[miss] = f2, b2
            if want_height:
                h[miss] = h2
        t2 = time.perf_counter()
        hit = np.flatnonzero(face >= 0)
        every = len(hit) == len(face)  # the common case: skip the gathers
        take = (lambda x: x) if every else (lambda x: x[..., hit])
        frame = (take(a["N"]), take(a["T"]), take(self.face_w[low_face])) if "frame" in self.needs else None
        texel = pick(rec.texel)
        s = Samples(self.scene, self.settings, take(texel), take(pick(rec.stratum)), take(face), bary if every else bary[hit],  # (N, 3): samples on axis 0
                   
                    None if h is None else take(h), frame, occluders=self.occluders[g],
                    prepared=self.prepared)
        values = {spec.name: spec.sample(s) for spec in self.specs} if len(hit) else {}
        with self._lock:
            c = self.counts
            c["rays"] += len(texel) + 2 * len(miss)
            c["second_try"] += len(miss)
            c["hits"] += len(hit)
            group = c["groups"].setdefault(g, {"rays": 0, "samples": 0, "hits": 0})
            group["rays"] += len(texel) + 2 * len(miss)
            group["samples"] += len(texel)
            group["hits"] += len(hit)
            for name, cast in s.counts.items():
                c["map_rays"][name] = c["map_rays"].get(name, 0) + cast
        return texel, hit, values, t2 - t1


def _load_high(high, bar):
    if isinstance(high, (list, tuple)):  # several files: their parts are the high's parts
        from .groups import load_many

        return load_many(high, "high", bar)
    return load_mesh(high, "high", bar)


def _load_inputs(high, low, cage, timer, warn, progress=None):
    with timer.stage("load"), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        bar = None if progress is None else progress is True  # a loading bar only with the cast's bar
        high_mesh = high.mesh if isinstance(high, HighScene) else _load_high(high, bar)
        low_mesh = load_mesh(low, "low") if low is not None else None  # None: decimated from high
        cage_mesh = load_mesh(cage, "cage") if cage is not None else None
    warn.extend(str(w.message) for w in caught)
    if cage_mesh is not None and (cage_mesh.faces.shape != low_mesh.faces.shape
                                  or not np.array_equal(cage_mesh.faces, low_mesh.faces)):
        raise UsageError("cage must have the same topology as the low mesh (same vertices and faces)")
    return high_mesh, low_mesh, cage_mesh


def bake(high, low, size=1024, samples=4, maps=("normal", "object_normal"), ray_distance=None, cage=None,
         padding=16, normal_convention="opengl", bit_depth=8, unwrap="auto", threads=None,
         ray_normals="averaged", keep_backfaces=False, progress=None, unwrap_timeout=300.0,
         tangents="mikktspace", decimate=None, match="auto", ao_occluders="all", udim="auto", format="png",
         **map_options) -> BakeResult:
    """Bake maps from ``high`` onto ``low`` (or onto ``high`` decimated); see the module contract."""
    for h in high if isinstance(high, (list, tuple)) and high else [high]:
        validate.mesh_source("high", h, extra=(HighScene,))
    if low is not None:
        validate.mesh_source("low", low)
    if cage is not None:
        validate.mesh_source("cage", cage)
    _check_low_source(low, decimate, cage, unwrap)
    settings = make_settings(size=size, samples=samples, maps=maps, ray_distance=ray_distance, padding=padding,
                             normal_convention=normal_convention, bit_depth=bit_depth, unwrap=unwrap,
                             threads=threads, ray_normals=ray_normals, keep_backfaces=keep_backfaces,
                             unwrap_timeout=unwrap_timeout, tangents=tangents, match=match,
                             ao_occluders=ao_occluders, udim=udim, format=format, **map_options)
    _check_memory(settings, high)
    start = time.perf_counter()
    timer, warn = _Timer(), settings.unused_options()
    high_mesh, low_mesh, cage_mesh = _load_inputs(high, low, cage, timer, warn, progress)
    if low_mesh is None:
        from .decimate import decimate as decimate_mesh

        with timer.stage("decimate"):
            low_mesh = decimate_mesh(high_mesh, faces=decimate)
        decimated = low_mesh.metadata["decimate"]
    low_mesh, vertex_map, frames = _prepare_low(low_mesh, settings, timer)
    tiles = _plan_tiles(settings, low_mesh, warn)  # before the scene: a refusal costs no casting
    if cage_mesh is not None:
        cage_mesh = _remap_cage(cage_mesh, low_mesh, vertex_map)
    prepared = {m: MAPS[m].prepare(high_mesh, settings, warn) for m in settings.maps if MAPS[m].prepare}
    threads = settings.threads or default_threads()
    with timer.stage("scene"):
        scene = high if isinstance(high, HighScene) else HighScene.from_mesh(high_mesh)
        groups = _plan_groups(settings, scene, low_mesh, high_mesh, warn)
        if _needs_whole_scene(settings, groups):
            scene.commit()  # BVH now; otherwise built only if something casts into it
    normals = low_ray_normals(low_mesh, settings.ray_normals)
    with timer.stage("ray_distance"):
        face_distance = _group_distances(settings, groups, cage_mesh, low_mesh, normals, threads)
        if face_distance is None:
            distance, source = _ray_distance(settings, scene, low_mesh, normals, cage_mesh, threads)
        else:
            distance, source = float(max(groups.distances)), "auto"
    extra = None
    if any("frame" in MAPS[m].needs for m in settings.maps):
        # When the ray normals are the vertex normals (smooth meshes), interpolate them once.
        same = np.array_equal(normals, np.asarray(low_mesh.vertex_normals))
        extra = {"T": frames[:, :3]} if same else {"N": low_mesh.vertex_normals, "T": frames[:, :3]}
    rays = RaySetup(low_mesh, normals, distance if face_distance is None else face_distance, cage_mesh, extra)
    result = _bake_tiles(tiles, scene, low_mesh, frames, rays, settings, timer, progress, groups, threads,
                         dict(warn=warn, start=start, distance=distance, distance_source=source, high_mesh=high_mesh,
                              prepared=prepared))
    highs = list(high) if isinstance(high, (list, tuple)) else [getattr(high, "path", high)]
    result.report["low"]["stem"] = _stem(low) if low is not None else _stem(highs[0], "_high")
    if low is None:
        result.report["low"]["decimated"] = decimated
    result.inputs = tuple(p for p in (*highs, low, cage) if isinstance(p, (str, os.PathLike)))
    return result


def _bake_tiles(tiles, scene, low_mesh, frames, rays, settings, timer, progress, groups, threads, info):
    """The finished BakeResult: one map set, or one per UDIM tile (its UVs moved into the unit square)."""
    from .finish import finish
    from .udim import combine, offset

    uv = np.asarray(low_mesh.visual.uv, dtype=np.float64)
    results, group_counts = {}, {}
    for tile in tiles or [None]:
        tile_uv = uv if tile is None else uv - np.asarray(offset(tile), dtype=np.float64)
        rasteriser, baker = _cast_map(tile_uv, scene, low_mesh, frames, rays, settings, timer, progress, groups,
                                      threads, info["prepared"])
        results[tile] = finish(baker.acc, baker, rasteriser, settings, low_mesh, frames, timer, list(info["warn"]),
                               info["start"], distance=info["distance"], distance_source=info["distance_source"],
                               high_mesh=info["high_mesh"], prepared=info["prepared"])
        for g, c in baker.counts["groups"].items():
            total = group_counts.setdefault(g, dict.fromkeys(c, 0))
            total.update({k: total[k] + v for k, v in c.items()})
    result = combine(results) if tiles else results[None]
    if groups.grouped:
        from .groups import report_groups

        result.report["groups"] = report_groups(groups, group_counts, info["distance"])
    return result


def _cast_map(uv, scene, low_mesh, frames, rays, settings, timer, progress, groups, threads, prepared=None):
    """Rasterise ``uv`` and cast every band of the map over the thread pool: (rasteriser, baker)."""
    width, height = settings.size
    rasteriser = UVRasteriser(uv, low_mesh.faces, width, height, settings.samples)
    acc = _Accumulator(width, height, settings.maps)
    baker = _BandBaker(scene, low_mesh, frames, rays, rasteriser, settings, acc, timer, progress, groups, prepared)
    bands = rasteriser.band_rows(_band_samples(settings))
    bar = _progress_bar(progress, rasteriser)
    if bar is not None:
        baker.progress = bar.update
    pool = ThreadPoolExecutor(max_workers=threads)
    try:
        list(pool.map(baker.run, bands))
    finally:  # on Ctrl-C / SIGTERM, bands not yet started are dropped, not run to the end
        pool.shutdown(wait=True, cancel_futures=True)
        if bar is not None:
            bar.close()
    return rasteriser, baker


def _plan_tiles(settings, low_mesh, warn) -> list:
    """The UDIM tiles the low's UVs touch ([] for one map in [0, 1]); refuses what cannot fit in memory."""
    from . import udim

    tiles, notes = udim.plan_tiles(low_mesh.visual.uv, low_mesh.faces, settings.udim,
                                   low_mesh.metadata.get("name", "low mesh"))
    warn.extend(notes)
    if len(tiles) > 1:
        w, h = settings.size
        finished = w * h * sum(4 * MAPS[m].channels + 2 for m in settings.maps)  # float maps + encoding
        udim.check_memory(finished, tiles, settings.size, memory.available_bytes() - estimate_bytes(settings))
    return tiles


def _band_samples(settings) -> int:
    """Samples per band: fewer when maps cast rays of their own, so bands stay short and balance the threads."""
    own = sum(MAPS[m].rays(settings) for m in settings.maps if MAPS[m].rays is not None) / settings.samples
    return max(1024, int(_BAND_SAMPLES / (1 + own / 8)))


def _stem(source, suffix="_low"):
    from .output import stem_of

    return stem_of(source, suffix) if isinstance(source, (str, bytes)) or hasattr(source, "__fspath__") else None


def _check_low_source(low, decimate, cage, unwrap):
    """Exactly one of a low mesh and ``decimate=N``; a decimated low has no cage and is always unwrapped."""
    if (low is None) == (decimate is None):
        raise UsageError("give a low mesh or decimate=N (a triangle count for a low made from the high), "
                         "not both or neither")
    if decimate is None:
        return
    validate.integer("decimate (the low's triangle count)", decimate, lo=4)
    if cage is not None:
        raise UsageError("a cage needs a given low mesh (same topology); it cannot go with decimate")
    if unwrap == "never":
        raise UsageError("a decimated low has no UVs: unwrap cannot be 'never' with decimate")


def _progress_bar(progress, rasteriser):
    """A tqdm bar on stderr when ``progress`` is True (callables are used as they are)."""
    if progress is not True:
        return None
    from tqdm import tqdm

    total = rasteriser.estimated_samples()
    return tqdm(total=total, unit="ray", unit_scale=True, desc="casting rays", leave=False,
                dynamic_ncols=True)


def estimate_bytes(settings, high_triangles: int = 0) -> int:
    """Peak memory of a bake: its maps (measured: ~1.6 GB at 4096^2 with two normal maps) plus
    the high mesh and its Embree scene (measured: ~260 bytes per triangle at 5.2M triangles)."""
    width, height = settings.size
    per_texel = 40 + sum(MAPS[m].bytes_per_texel for m in settings.maps)
    return width * height * per_texel + HIGH_BYTES_PER_TRIANGLE * high_triangles + (300 << 20)


HIGH_BYTES_PER_TRIANGLE = 260
# File bytes per triangle, per format, to count a high's triangles from its size before reading
# it: a binary PLY face row plus half a float32 vertex (19), STL's 50-byte records; for OBJ, 60
# is between a sculpt with positions only (~41: "f a b c" plus half a "v" line, 7-digit indices)
# and one with normals (~82) or UVs too (~110).
_FILE_BYTES_PER_TRIANGLE = {".obj": 60, ".ply": 19, ".stl": 50, ".off": 40}


def high_triangles(high) -> int:
    """Triangles of ``high`` for the estimate: counted when loaded, bounded by its file's size when not."""
    import os
    from pathlib import Path

    if isinstance(high, HighScene):
        return 0  # already in memory
    if hasattr(high, "faces"):
        return len(high.faces)
    try:
        path = Path(os.fspath(high))
        return path.stat().st_size // _FILE_BYTES_PER_TRIANGLE.get(path.suffix.lower(), 40)
    except (OSError, TypeError):
        return 0  # a missing file is reported by the loader


def _check_memory(settings, high=None):
    need, have = estimate_bytes(settings, high_triangles(high)), memory.available_bytes()
    if need > 0.9 * have:
        w, h = settings.size
        raise UsageError(f"a {w}x{h} bake of {', '.join(settings.maps)} needs about {need / 2**30:.1f} GiB, "
                         f"more than the {have / 2**30:.1f} GiB available; use a smaller --size or fewer maps")


def _remap_cage(cage_mesh, low_mesh, vertex_map):
    import trimesh

    vertices = np.asarray(cage_mesh.vertices)
    if "unwrap_vmapping" in low_mesh.metadata:
        vertices = vertices[low_mesh.metadata["unwrap_vmapping"]]
    return trimesh.Trimesh(vertices=vertices[vertex_map], faces=low_mesh.faces, process=False)


def _plan_groups(settings, scene, low_mesh, high_mesh, warn):
    """The bake groups, each with its scene (meshbake.groups)."""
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


def _ray_distance(settings, scene, low_mesh, normals, cage_mesh, threads):
    if cage_mesh is not None:
        span = np.linalg.norm(np.asarray(cage_mesh.vertices) - np.asarray(low_mesh.vertices), axis=1)
        return float(max(span.max(), 1e-9)), "cage"
    if settings.ray_distance is not None:
        return float(settings.ray_distance), "user"
    d, _ = auto_ray_distance(scene, low_mesh, normals, threads=threads)
    return d, "auto"
