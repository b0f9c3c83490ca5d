"""The band stage of a bake: rasterised samples -> rays -> per-map values, summed per texel.

Contract
- ``BandBaker.run((row0, row1))`` is called concurrently on disjoint bands of
  texel rows: it rasterises the band (``raster.UVRasteriser``), casts each
  bake group's samples into that group's scene (a second, longer try for the
  misses), builds one :class:`meshbake.maps.samples.Samples` record of the hit
  samples and hands it to every requested map, then adds the values to the
  ``Accumulator``. ``counts`` holds rays, hits, samples and per-group figures.
- ``Accumulator``: per-texel sums (or majority labels) of every sampling map,
  plus ``covered`` (samples) and ``hits`` per texel, and the QA's per-texel
  figures (:mod:`meshbake.baking.qa`): ``near`` (hit samples whose hit came
  within 10% of either end of the ray, or past its far end: found by the
  second try), ``skew`` (the sum over samples of the angle in degrees between
  the ray and the low face's normal) and ``face`` (a low face covering the
  texel, -1 where none).
- ``Timer``: wall seconds per stage, so the stages add up to the total. The
  bands run concurrently: each band's thread seconds per stage (rasterise,
  cast, map_rays: the rays ao / bent-normal / thickness cast themselves,
  encode: the rest of the band) share out the pool's wall time in proportion
  (``Timer.parallel``); ``Timer.report`` adds ``other`` (whatever no stage
  covers) and ``total``.
"""

from __future__ import annotations

import contextlib
import threading
import time

import numpy as np

from meshbake.maps import MAPS
from meshbake.maps.samples import Samples
from meshbake.maps.vote import majority

from .groups import ungrouped
from .rays import heights

NEAR_LIMIT = 0.10  # a hit within this fraction of the ray length from either end is "near the limit"


class Accumulator:
    """Per-texel sums over the samples of each texel (bands write disjoint rows).

    ``sums[name]`` is (texels, channels) for every requested map that samples.
    """

    def __init__(self, width, height, maps):
        n = width * height
        self.width = width
        self.covered = np.zeros(n, dtype=np.int32)
        self.hits = np.zeros(n, dtype=np.int32)
        self.near = np.zeros(n, dtype=np.int32)
        self.skew = np.zeros(n, dtype=np.float64)
        self.face = np.full(n, -1, dtype=np.int32)
        self.sums = {name: np.zeros((n, MAPS[name].channels), dtype=MAPS[name].accumulate)
                     for name in maps if MAPS[name].sample is not None}
        for name in maps:
            if MAPS[name].combine == "majority":
                self.sums[name][:] = -1

    def add_qa(self, row0, row1, texel, near, skew, face):
        """The QA figures of a band's samples: ``near`` (bool), ``skew`` (degrees), ``face`` (low face) per sample."""
        base = row0 * self.width
        count = (row1 - row0) * self.width
        local = texel - base
        sl = slice(base, base + count)
        self.near[sl] += np.bincount(local[near], minlength=count).astype(np.int32)
        self.skew[sl] += np.bincount(local, weights=skew, minlength=count)
        self.face[texel] = face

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
                if k not in MAPS[name].fixed:
                    acc[sl, k] += np.bincount(lh, weights=val[k], minlength=count)


class Timer:
    """Wall seconds per stage; see the module contract."""

    def __init__(self):
        self.t = {}
        self._thread = {}  # thread seconds per stage inside the current parallel() block
        self._lock = threading.Lock()

    def add(self, name, seconds):
        self.t[name] = self.t.get(name, 0.0) + seconds

    def add_thread(self, name, seconds):
        """Thread seconds of a stage run on a pool thread (inside ``parallel``)."""
        with self._lock:
            self._thread[name] = self._thread.get(name, 0.0) + seconds

    @contextlib.contextmanager
    def parallel(self):
        """Share the block's wall time among the stages its threads ran, by their thread seconds."""
        self._thread = {}
        start = time.perf_counter()
        try:
            yield
        finally:
            wall = time.perf_counter() - start
            spent = sum(self._thread.values())
            for name, seconds in (self._thread.items() if spent > 0 else [("other", 1.0)]):
                self.add(name, wall * seconds / (spent or 1.0))

    def report(self, start) -> dict:
        """{stage: wall seconds, "other": the rest, "total": seconds since ``start``}, rounded."""
        total = time.perf_counter() - start
        out = {k: round(v, 4) for k, v in self.t.items() if k != "other"}
        out["other"] = round(max(total - sum(v for k, v in self.t.items() if k != "other"), 0.0), 4)
        out["total"] = round(total, 4)
        return out

    @contextlib.contextmanager
    def stage(self, name):
        start = time.perf_counter()
        try:
            yield
        finally:
            self.add(name, time.perf_counter() - start)


class BandBaker:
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
        self.records_qa = getattr(settings, "records_qa", True)
        self.face_normal = np.asarray(low.face_normals, dtype=np.float64) if self.records_qa else None  # QA skew
        self.face_w = np.where(frames[faces, 3].sum(axis=1) < 0, -1.0, 1.0).astype(np.float32)
        self.specs = [MAPS[m] for m in settings.maps if MAPS[m].sample is not None]
        self.needs = set().union(*(spec.needs for spec in self.specs))
        self.counts = {"rays": 0, "second_try": 0, "hits": 0, "samples": 0, "overlap": 0, "overlap_texels": 0,
                       "overlap_faces": [], "map_rays": {},
                       "groups": {}}
        self._lock = threading.Lock()  # bands finish on several threads; += is not atomic

    def run(self, band):
        row0, row1 = band
        t0 = time.perf_counter()
        rec = self.rasteriser.band(row0, row1)
        t1 = time.perf_counter()
        texels, hits, values, qa, cast_s, map_s = [], [], [], [], 0.0, 0.0
        for g, idx in self.groups.split(rec.face):  # one part of the band per bake group
            if g < 0:
                continue  # a low part left as background: not covered
            pick = (lambda x: x) if idx is None else (lambda x, i=idx: x[..., i])
            texel, hit, vals, q, dt, dm = self._run_group(g, rec, pick)
            hits.append(hit + sum(len(t) for t in texels))
            qa.append(q)
            texels.append(texel)
            values.append(vals)
            cast_s, map_s = cast_s + dt, map_s + dm
        texel = texels[0] if len(texels) == 1 else np.concatenate(texels or [rec.texel[:0]])
        hit = hits[0] if len(hits) == 1 else np.concatenate(hits or [np.zeros(0, np.int64)])
        merged = values[0] if len(values) == 1 else {
            k: np.concatenate([v[k] for v in values if k in v], axis=-1) for k in set().union(*values)}
        self.acc.add(row0, row1, texel, hit, merged)
        if qa and qa[0][0] is None:  # no QA records: the low face per texel only
            self.acc.face[texel] = np.concatenate([q[2] for q in qa])
        elif qa:
            self.acc.add_qa(row0, row1, texel, *(np.concatenate(parts) for parts in zip(*qa)))
        t3 = time.perf_counter()
        with self._lock:
            self.timer.add_thread("rasterise", t1 - t0)
            self.timer.add_thread("cast", cast_s)
            if map_s:
                self.timer.add_thread("map_rays", map_s)
            self.timer.add_thread("encode", t3 - t1 - cast_s - map_s)
            self.counts["samples"] += len(rec)
            self._count_overlap(rec.stats)
            if self.progress is not None:
                self.progress(len(rec))

    def _count_overlap(self, stats):
        c = self.counts
        c["overlap"] += stats.get("overlapping_samples", 0)
        c["overlap_texels"] += stats.get("overlapping_texels", 0)  # bands hold disjoint texels
        c["overlap_faces"] = sorted(set(c["overlap_faces"]) | set(stats.get("overlapping_faces", ())))[:8]

    def _run_group(self, g, rec, pick):
        """(texels, indices of hit samples, {map: values}, (near, skew, low face) per sample, seconds casting,
        seconds of the maps' own rays) of one group's samples."""
        t1 = time.perf_counter()
        scene, keep = self.scenes[g], self.settings.keep_backfaces
        low_face = pick(rec.face)
        low_bary = pick(rec.bary.T).T
        a = self.rays.rays(low_face, low_bary)
        p, n, origins, directions = a["p"], a["n"], a["origin"], a["direction"]
        face, bary, t, cast = self.rays.first_hits(scene, a, low_face, low_bary, keep, threads=1)
        want_height = "height" in self.needs
        h = heights(p, n, origins, directions, t) if want_height else None
        miss = np.flatnonzero(face < 0)
        # The low face under each sample is kept always (the denoiser's charts); near and skew for the QA only.
        qa = self._qa(face, t, a["tmax"], directions, low_face) if self.records_qa else (None, None, low_face)
        if len(miss):
            f2, b2, h2 = self.rays.second_try(scene, p[:, miss], n[:, miss], keep, threads=1)
            face, bary = face.copy(), np.array(bary)
            face[miss], bary[miss] = f2, b2
            if qa[0] is not None:
                qa[0][miss] = f2 >= 0  # found past the ray's far end: the ray distance was too short there
            if want_height:
                h[miss] = h2
        t2 = time.perf_counter()
        hit = np.flatnonzero(face >= 0)
        every = len(hit) == len(face)  # the common case: skip the gathers
        take = (lambda x: x) if every else (lambda x: x[..., hit])
        frame = (take(a["N"]), take(a["T"]), take(self.face_w[low_face])) if "frame" in self.needs else None
        texel = pick(rec.texel)
        s = Samples(self.scene, self.settings, take(texel), take(pick(rec.stratum)), take(face),
                    bary if every else bary[hit],  # (N, 3): samples on axis 0
                    None if h is None else take(h), frame, occluders=self.occluders[g],
                    prepared=self.prepared)
        values, map_s = {}, 0.0
        for spec in self.specs if len(hit) else ():
            t = time.perf_counter()
            values[spec.name] = spec.sample(s)
            if spec.rays is not None:  # ao, bent normal, thickness: their rays are a stage of their own
                map_s += time.perf_counter() - t
        with self._lock:
            c = self.counts
            c["rays"] += cast + 2 * len(miss)
            c["second_try"] += len(miss)
            c["hits"] += len(hit)
            group = c["groups"].setdefault(g, {"rays": 0, "samples": 0, "hits": 0})
            group["rays"] += cast + 2 * len(miss)
            group["samples"] += len(texel)
            group["hits"] += len(hit)
            for name, cast in s.counts.items():
                c["map_rays"][name] = c["map_rays"].get(name, 0) + cast
        return texel, hit, values, qa, t2 - t1, map_s

    def _qa(self, face, t, tmax, directions, low_face):
        """(near-limit, skew in degrees, low face) per sample of the first ray (see the module contract)."""
        t = np.where(face >= 0, t, np.nan)
        near = (t < NEAR_LIMIT * tmax) | (t > (1.0 - NEAR_LIMIT) * tmax)
        fn = self.face_normal[low_face]
        cos = -(directions[0] * fn[:, 0] + directions[1] * fn[:, 1] + directions[2] * fn[:, 2])
        return near, np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))), low_face
