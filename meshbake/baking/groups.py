"""Bake groups: which high-poly parts the rays of each low-poly part may hit.

Contract
- Parts of a loaded mesh: ``meshbake.io.parts.face_parts(mesh) -> (labels (F,) int32, names)``.
  They come from ``mesh.metadata["parts"]`` (``{"names": [...], "labels":
  (F,)}``, set by :mod:`meshbake.io.load` for glTF nodes and trimesh scenes and
  by :func:`load_many` for several files) or, for OBJ, from the ``o`` lines
  (else the ``g`` lines) that :mod:`meshbake.io.obj` keeps. Faces before
  the first name belong to the part "" (unnamed). Parts of the same name are
  one part.
- ``base_name(name)``: the name with one trailing ``_low``/``_high``/
  ``_lp``/``_hp`` (case-insensitive, also ``-`` or ``.`` before it) removed;
  the batch patterns' suffixes are the same words.
- ``plan_groups(low, high, mode) -> BakeGroups``: ``mode`` "by-name" (a low
  part takes rays only against the high parts of the same base name),
  "fallback-all" (the same, but a low part with no match takes the whole
  high) or "off" (one group: the whole high), or "auto": "by-name" when both
  sides have named parts and at least one name matches, else "off" (a
  single-part low named "Cube" and a high named "sculpt" still bake). An
  unmatched low part is a warning and, except with fallback-all, is left as
  background (its texels are not covered: the maps' background, reached
  only by padding).
- ``BakeGroups``: ``low_group`` (F_low,) int32 (-1 background), ``high_faces``
  [group] the high face indices (None = all of it), ``names`` [group] the
  base names, ``split(low_face)`` -> [(group, sample indices or None for
  all)] for one band.
- :class:`GroupScene`: the high faces of one group as their own Embree scene
  (embreex does not expose Embree's geometry masks, so one scene per group;
  their BVHs together cost what one BVH of the whole high does). Its hits
  carry the whole high's face indices; normals come from the whole high.
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass

import numpy as np

from meshbake.core.errors import InputError, UsageError
from meshbake.io.parts import face_parts

from .options import MATCH_MODES

_SUFFIX = re.compile(r"[_.\-](low|high|lp|hp)$", re.IGNORECASE)


def base_name(name: str) -> str:
    return _SUFFIX.sub("", name)


def _named(names) -> bool:
    return any(names)


def load_many(sources, role: str, progress=None):
    """Several files (or meshes) as one mesh whose parts are their parts; a file without named parts
    is one part named after the file's stem. Two files holding a part of the same name are an error."""
    import trimesh

    from meshbake.io.load import load_mesh

    meshes, names, labels, owner = [], [], [], {}
    for src in sources:
        m = load_mesh(src, role, progress)
        lab, nm = face_parts(m)
        if not _named(nm) and not isinstance(src, trimesh.Trimesh):
            nm = [str(_stem(src))]
        file_name = m.metadata.get("name", role)
        index = []
        for part in nm:
            if part in owner and part:
                raise InputError(f"{role} part '{part}' is in both {owner[part]} and {file_name}: "
                                 "rename one so parts match by name unambiguously")
            owner[part] = file_name
            if part not in names:
                names.append(part)
            index.append(names.index(part))
        labels.append(np.asarray(index, dtype=np.int32)[lab])
        meshes.append(m)
    from meshbake.io.load import concatenate_meshes

    mesh = concatenate_meshes(meshes)
    mesh.metadata["parts"] = {"names": names, "labels": np.concatenate(labels)}
    mesh.metadata["name"] = ", ".join(m.metadata.get("name", role) for m in meshes)
    return mesh


def _stem(src):
    import os
    from pathlib import Path

    return Path(os.fspath(src)).stem


@dataclass
class BakeGroups:
    low_group: np.ndarray
    high_faces: list
    names: list
    mode: str
    scenes: list | None = None  # set by the pipeline: group_scenes()
    distances: list | None = None  # each group's auto ray distance, when it has its own
    low_parts: list | None = None  # [group] the low part names in it

    @property
    def grouped(self) -> bool:
        return self.mode != "off"

    def split(self, low_face: np.ndarray) -> list:
        """[(group, sample indices)] of a band's samples (indices None when all share one group)."""
        g = self.low_group[low_face]
        if len(g) == 0 or (g[0] == g).all():
            return [(int(g[0]) if len(g) else 0, None)]
        order = np.argsort(g, kind="stable")
        cuts = np.flatnonzero(np.diff(g[order])) + 1
        return [(int(g[chunk[0]]), chunk) for chunk in np.split(order, cuts)]


def ungrouped(n_faces: int) -> BakeGroups:
    return BakeGroups(np.zeros(n_faces, np.int32), [None], [""], "off")


def plan_groups(low, high, mode: str = "auto") -> tuple:
    """(BakeGroups, warnings) for a loaded low and high (see the contract)."""
    if mode not in MATCH_MODES:
        raise UsageError(f"match must be one of {', '.join(MATCH_MODES)}, got {mode!r}")
    low_labels, low_names = face_parts(low)
    high_labels, high_names = face_parts(high)
    low_base = [base_name(n) for n in low_names]
    high_base = [base_name(n) for n in high_names]
    if mode == "auto":
        named = _named(low_names) and _named(high_names)
        mode = "by-name" if named and set(low_base) & set(high_base) else "off"
    if mode == "off":
        return ungrouped(len(low.faces)), []
    warn, groups, group_of_part, members = [], [], [], []
    for name, base in zip(low_names, low_base):
        if base in high_base or mode == "fallback-all":
            key = base if base in high_base else None
        else:
            warn.append(f"low part '{name or '(unnamed)'}' has no high part named '{base}_high' (or '{base}'): "
                        "left as background (--match fallback-all bakes it against the whole high)")
            group_of_part.append(-1)
            continue
        if key not in groups:
            groups.append(key)
            members.append([])
        group_of_part.append(groups.index(key))
        members[groups.index(key)].append(name)
    high_faces = []
    for key in groups:
        if key is None:
            high_faces.append(None)
            continue
        parts = [i for i, b in enumerate(high_base) if b == key]
        high_faces.append(np.flatnonzero(np.isin(high_labels, parts)))
    low_group = np.asarray(group_of_part, dtype=np.int32)[low_labels] if group_of_part else low_labels
    names = ["*" if k is None else k for k in groups]
    return BakeGroups(low_group, high_faces, names, mode, low_parts=members), warn


class GroupScene:
    """One group's high faces as their own Embree scene; hits name the whole high's faces."""

    def __init__(self, high, faces: np.ndarray):
        from .raycast import HighScene

        used, inverse = np.unique(high.faces[faces], return_inverse=True)
        self.own = HighScene(high.vertices[used], inverse.reshape(-1, 3))
        self.high, self.face_map = high, np.asarray(faces, dtype=np.int64)
        self.vertices, self.faces, self.bounds = high.vertices, high.faces, self.own.bounds
        self.diagonal = self.own.diagonal

    def commit(self) -> "GroupScene":
        self.own.commit()
        return self

    def intersect(self, origins, directions, tmax, keep_backfaces=False, threads=None, progress=None):
        hits = self.own.intersect(origins, directions, tmax, keep_backfaces, threads, progress)
        hits.face = np.where(hits.face >= 0, self.face_map[np.maximum(hits.face, 0)], -1)
        return hits

    def occluded(self, origins, directions, tmax, threads=None):
        return self.own.occluded(origins, directions, tmax, threads)

    def interpolate_normals(self, face, bary):
        return self.high.interpolate_normals(face, bary)


def group_scenes(high, groups: BakeGroups) -> list:
    """A scene per group: the whole high where a group takes all of it, a GroupScene otherwise."""
    return [high if f is None else GroupScene(high, f).commit() for f in groups.high_faces]


def group_distances(groups, scenes, low, normals, threads) -> tuple:
    """(per-low-face auto ray distance (F,), [distance per group]): each group's own auto distance."""
    import trimesh

    from .rays import auto_ray_distance

    faces = np.asarray(low.faces)
    per_face = np.zeros(len(faces), dtype=np.float64)
    out = []
    for g, scene in enumerate(scenes):
        sel = groups.low_group == g
        if not sel.any():
            out.append(0.0)
            continue
        used, inverse = np.unique(faces[sel], return_inverse=True)
        part = trimesh.Trimesh(np.asarray(low.vertices)[used], inverse.reshape(-1, 3), process=False)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            d, _ = auto_ray_distance(scene, part, normals[used], threads=threads)
        per_face[sel] = d
        out.append(d)
    return per_face, out


def report_groups(groups, counts: dict, distance: float) -> list:
    """The report's entry per bake group: its parts, samples, rays, hit fraction and ray distance."""
    out = []
    for g, name in enumerate(groups.names):
        c = counts.get(g, {"rays": 0, "samples": 0, "hits": 0})
        d = distance if groups.distances is None else groups.distances[g]
        out.append({"name": name, "low_parts": groups.low_parts[g], "rays": c["rays"], "samples": c["samples"],
                    "hit_fraction": c["hits"] / max(c["samples"], 1), "ray_distance": float(d)})
    return out
