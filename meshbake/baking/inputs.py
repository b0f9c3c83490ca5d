"""The bake's inputs, before any ray: the high, low and cage loaded and checked, the low unwrapped (when it
needs UVs) and its tangent frames made, and the maps' textures read ahead.

Contract
- ``load_inputs(high, low, cage, timer, warn, progress)`` -> (high mesh, low mesh or None: decimated from
  the high, cage mesh or None); a cage must have the low's topology (``UsageError``).
- ``check_low_source(low, decimate, cage, unwrap)``: exactly one of a low and ``decimate=N``.
- ``prepare_low(low, settings, timer)`` -> (low, vertex map, frames): unwrapped when it needs UVs
  (:mod:`meshbake.mesh.uv_unwrap`), split by its tangent space (:mod:`meshbake.mesh.tangent_space`);
  ``tangents_report(...)`` the report's account of its tangents; ``remap_cage`` the cage on the split low.
- ``read_textures_ahead(high, settings)``: the textures the maps read, read on threads while the rest
  of the bake is made (:func:`meshbake.maps.textures.read_ahead`); its ``help()`` runs what is still queued.
"""

from __future__ import annotations

import warnings

import numpy as np

from meshbake.core import validate
from meshbake.core.errors import InputError, MeshbakeError, UsageError
from meshbake.core.threads import default_threads
from meshbake.io.load import load_mesh
from meshbake.maps import MAPS
from meshbake.mesh.tangent_space import split_tangent_space
from meshbake.mesh.uv_unwrap import has_uvs, needs_unwrap, unwrap

from .options import OPTIONS, padding_texels
from .raycast import HighScene

DECIMATED_UNWRAP_HINT = ("for a decimated low, a larger --size or a smaller --padding gives xatlas room to "
                         "pack its charts")


def prepare_low(low, settings, timer):
    if needs_unwrap(low, settings.unwrap):
        with timer.stage("unwrap"):
            try:
                gap = padding_texels(settings.padding)  # fill: charts packed as far apart as the default
                low = unwrap(low, size=settings.size, padding=OPTIONS["padding"].default if gap is None else gap,
                             timeout=settings.unwrap_timeout,
                             hint=DECIMATED_UNWRAP_HINT if "decimate" in low.metadata else None)
            except MeshbakeError as exc:  # name the file: xatlas's own message cannot
                raise type(exc)(f"{low.metadata.get('name', 'low mesh')}: {exc}") from None
    elif not has_uvs(low):
        name = low.metadata.get("name", "low mesh")
        raise InputError(f"{name}: has no UVs and unwrap is 'never' (add UVs, or use --unwrap auto)")
    else:
        check_partial_uvs(low)
    timer.t.setdefault("unwrap", 0.0)
    with timer.stage("tangents"):
        return split_tangent_space(low, settings.tangents)


def tangents_report(low, vertex_map, frames, settings, warn) -> dict:
    """report["low"]["tangents"]: where the frames came from and whether a glTF low's TANGENT was replaced."""
    from meshbake.io.load import file_tangents

    own = file_tangents(low)
    out = {"method": settings.tangents, "file_has_tangents": own is not None, "tangents_replaced": False}
    if own is None or settings.tangents == "file":
        return out
    theirs = own[vertex_map]
    ok = np.isfinite(theirs).all(axis=1)
    cos = np.sum(frames[:, :3] * theirs[:, :3], axis=1)
    differ = ok & ((cos < np.cos(np.radians(1.0))) | (np.sign(frames[:, 3]) != np.sign(theirs[:, 3])))
    count = len(np.unique(vertex_map[differ]))
    out.update(tangents_replaced=True, tangents_differ=int(count))
    if count:
        warn.append(f"{low.metadata.get('name', 'low mesh')}: its TANGENT was replaced by "
                    f"{'MikkTSpace' if settings.tangents == 'mikktspace' else 'Lengyel'} tangents ({count} of "
                    f"{len(own)} vertices differ by more than 1 degree or in handedness; --tangents file keeps it)")
    return out


def check_partial_uvs(low) -> None:
    """A low baked in its own UVs needs them on every face: name the parts (or faces) without."""
    missing = low.metadata.get("uv_missing")
    if missing is None or not np.any(missing):
        return
    from meshbake.io.parts import face_parts

    labels, names = face_parts(low)
    named = [names[i] or "(unnamed)" for i in np.unique(labels[missing]) if i >= 0]
    faces = np.flatnonzero(missing)
    where = (f"part{'s' * (len(named) > 1)} {', '.join(repr(n) for n in named[:5])}" if named
             else f"faces {faces[0]}-{faces[-1]}")
    raise InputError(f"{low.metadata.get('name', 'low mesh')}: {len(faces):,} faces have no UVs ({where}); "
                     "add UVs there, or use --unwrap always")


def load_high(high, bar):
    if isinstance(high, (list, tuple)):  # several files: their parts are the high's parts
        from .groups import load_many

        return load_many(high, "high", bar)
    return load_mesh(high, "high", bar)


def load_inputs(high, low, cage, timer, warn, progress=None):
    with timer.stage("load"), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        bar = None if progress is None else progress is True  # a loading bar only with the cast's bar
        high_mesh = high.mesh if isinstance(high, HighScene) else load_high(high, bar)
        low_mesh = load_mesh(low, "low") if low is not None else None  # None: decimated from high
        cage_mesh = load_mesh(cage, "cage") if cage is not None else None
    warn.extend(dict.fromkeys(str(w.message) for w in caught))  # a file loaded twice warns once
    if cage_mesh is not None and (cage_mesh.faces.shape != low_mesh.faces.shape
                                  or not np.array_equal(cage_mesh.faces, low_mesh.faces)):
        raise UsageError(f"{cage_mesh.metadata.get('name', 'cage')}: the cage must have the same topology as the low "
                         f"mesh (same vertices and faces; it has {len(cage_mesh.faces):,} faces, the low "
                         f"{len(low_mesh.faces):,})")
    return high_mesh, low_mesh, cage_mesh


def read_textures_ahead(high_mesh, settings):
    """The textures the maps read (their ``slots``; "normal": the high's normal texture, for the maps that
    shade with it), read on ``threads - 1`` threads beside the main one (within the thread count) while the
    low, the frames, the scene and the ray distance are made; the main thread's ``help()`` before the maps
    prepare reads whatever is still queued. None when the maps read no textures."""
    from meshbake.maps.textures import read_ahead

    slots = {slot for m in settings.maps for slot in MAPS[m].slots}
    if any("shading" in MAPS[m].needs for m in settings.maps) and \
            settings.option("high_normal_texture") != "ignore":
        slots.add("normal")
    return read_ahead(high_mesh, slots, (settings.threads or default_threads()) - 1) if slots else None


def check_low_source(low, decimate, cage, unwrap):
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


def remap_cage(cage_mesh, low_mesh, vertex_map):
    import trimesh

    vertices = np.asarray(cage_mesh.vertices)
    if "unwrap_vmapping" in low_mesh.metadata:
        vertices = vertices[low_mesh.metadata["unwrap_vmapping"]]
    return trimesh.Trimesh(vertices=vertices[vertex_map], faces=low_mesh.faces, process=False)
