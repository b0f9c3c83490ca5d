"""Sampling the high's material textures at the hits: one function for every texture slot.

Contract
- ``prepare_slot(high, slot, what, warn, strict)`` -> the state a map keeps
  for one slot of :meth:`meshbake.io.surface.Material.ref` ("base_color",
  "metallic", "roughness", "emissive", "occlusion"): ``face_material`` (F,),
  ``sets`` {UV set: (V, 2)}, ``textures`` {material index: (the decoded
  texture's :class:`meshbake.mesh.interp.TextureSampler`, texcoord, uv
  matrix, (F,) bool missing or None)} and ``fallback`` (the warning, or None). Decoding finishes here (it starts
  on threads after the load, ``read_ahead``), before any band is cast (after
  the scene and the ray distance, which it overlaps): a texture that cannot be read is an ``InputError`` naming the
  material and the texture, only for the maps that read that slot. A
  required material extension meshbake does not implement is an error too
  (:func:`meshbake.io.surface.check_required`); the surface's problems
  (an unimplemented extension on a material) are warnings, each once.
- UV sets: the mesh's UVs (set 0) and the sets of ``surface.texcoords``.
  A high without the set a texture reads, or parts of it without set 0
  (``uv_missing``): a warning naming the materials / parts, and there the
  slot takes its material factor. With ``strict``, a texture reading a set
  >= 1 that (some of) the primitives with it lack is an ``InputError``
  naming the material, the slot and the set (``what`` names the slot).
- ``read_ahead(high, slots, threads)``: the textures of those slots read, and
  their samplers made, on threads while the bake goes on (the maps declare
  their ``slots``).
- ``texels(s, state)``: yields (material index, sample indices, (C, n)
  texels: the sampler's channels, a scalar slot's as (1, n)) per textured material
  of the hits in ``s``, bilinear through :func:`meshbake.mesh.uv_transform.lookup`.
  A sampler holds only the channels its slot reads (a lookup costs per
  channel): RGBA for base colour, RGB for emissive, its own channel for a
  scalar slot; slots reading the same channels of one texture with one wrap
  share it. The lookups, their coordinates and the interpolated UVs are
  shared in ``s.shared`` by every slot of the band (metallic and roughness
  reading one texture share its coordinates). ``sample indices`` is
  ``slice(None)`` when every hit is on that material (no copy of the UVs).
"""

from __future__ import annotations

import numpy as np

from meshbake.core.errors import InputError


def prepare_slot(high, slot: str, what: str, warn: list, strict: bool = True) -> dict:
    from meshbake.io.surface import check_required, surface_of

    surface = surface_of(high)
    check_required(surface)
    warn.extend(p for p in surface.problems if p not in warn)
    sets, missing = uv_sets(high, surface)
    refs = {i: r for i, r in ((i, m.ref(slot)) for i, m in enumerate(surface.materials)) if r is not None}
    if strict:
        _check_sets(surface, refs, what)
    notes = [_no_set(surface, refs, sets, what), _missing_parts(high, surface, refs, missing, what)]
    fallback = "; ".join(n for n in notes if n) or None
    warn.extend(n for n in notes if n)
    textures = {i: (_slot_sampler(r, surface.materials[i].name, slot), r.texcoord, r.uv_matrix,
                    missing.get(r.texcoord)) for i, r in refs.items() if r.texcoord in sets}
    from meshbake.mesh.interp import CornerTable

    used = {t[1] for t in textures.values()}
    table = CornerTable(high.faces, **{f"uv{k}": v for k, v in sets.items() if k in used}) if used else None
    fm = np.asarray(surface.face_material)
    single = int(fm[0]) if len(fm) and not (fm != fm[0]).any() else None  # one material on every face
    return {"face_material": surface.face_material, "sets": sets, "textures": textures, "fallback": fallback,
            "materials": surface.materials, "uv_table": table, "single_material": single}


# The channels a slot reads of an RGBA texture (a lookup costs per channel); a scalar slot reads its own.
_SLOT_CHANNELS = {"base_color": (0, 1, 2, 3), "emissive": (0, 1, 2)}


def _slot_sampler(ref, material: str, slot: str):
    """The sampler a slot reads (what ``prepare_slot`` asks and ``read_ahead`` makes: one cache entry)."""
    return ref.sampler(material, _SLOT_CHANNELS.get(slot))


def read_ahead(high, slots, threads: int):
    """Start reading the textures the high's materials have in ``slots`` and making the samplers
    ``prepare_slot`` will ask for (``"normal"``: reading the normal textures) on ``threads`` threads, not
    waiting: a :class:`meshbake.core.threads.Ahead`, whose ``help()`` the bake calls before the maps
    prepare; they then find them made, or wait for them (an error is raised there, in its turn)."""
    from meshbake.core.threads import Ahead
    from meshbake.io.surface import surface_of

    tasks = []
    for m in surface_of(high).materials:
        for slot in sorted(slots):
            if slot == "normal":
                nt = getattr(m, "normal_texture", None)
                if nt is not None:
                    tasks.append(lambda nt=nt, name=m.name: nt.source.codes(name))
                continue
            ref = m.ref(slot)
            if ref is not None:
                tasks.append(lambda ref=ref, name=m.name, slot=slot: _slot_sampler(ref, name, slot))
    return Ahead(tasks, threads)


def uv_sets(high, surface) -> tuple:
    """({set: (V, 2) UVs}, {set: (F,) bool no-such-UVs or absent}) the textures of ``high`` may read."""
    from meshbake.io.load import uv_missing

    uv = getattr(high.visual, "uv", None)
    sets = {k: v for k, (v, _) in surface.texcoords.items()}
    missing = {k: m for k, (_, m) in surface.texcoords.items() if m is not None}
    if uv is not None and len(uv) == len(high.vertices):
        sets.setdefault(0, np.asarray(uv, dtype=np.float64))
        own = uv_missing(high)
        if own is not None:
            missing[0] = own | missing[0] if 0 in missing else own
    return sets, missing


def _check_sets(surface, refs, what):
    for i, r in refs.items():
        lacking = r.texcoord >= 1 and (r.texcoord not in surface.texcoords or (
            surface.texcoords[r.texcoord][1] is not None
            and (surface.texcoords[r.texcoord][1] & (surface.face_material == i)).any()))
        if lacking:
            raise InputError(f"material {surface.materials[i].name!r}: its {what} texture ({r.source.label}) "
                             f"reads TEXCOORD_{r.texcoord}, which the high's primitives with it do not have")


def _fallback(surface) -> str:
    return "vertex" if surface.colors is not None else "material"


def _no_set(surface, refs, sets, what):
    lost = [i for i, r in refs.items() if r.texcoord not in sets]
    if not lost:
        return None
    names = ", ".join(repr(surface.materials[i].name) for i in lost)
    which = "no UVs" if all(refs[i].texcoord == 0 for i in lost) else "not the UV sets they read"
    instead = f"{_fallback(surface)} colour" if what == "base colour" else "factor"
    return f"the high has {which}: {what} of textured material(s) {names} is their {instead} instead"


def _missing_parts(high, surface, refs, missing, what):
    from meshbake.io.parts import face_parts

    on = [i for i, r in refs.items() if r.texcoord in missing]
    faces = np.zeros(len(surface.face_material), bool)
    for i in on:
        faces |= missing[refs[i].texcoord] & (surface.face_material == i)
    if not faces.any():
        return None
    labels, names = face_parts(high)
    parts = [names[j] or "(unnamed)" for j in np.unique(labels[faces])]
    shown = ", ".join(repr(p) for p in parts[:3]) + (f" and {len(parts) - 3} more" if len(parts) > 3 else "")
    instead = f"{_fallback(surface)} colour" if what == "base colour" else "material factor"
    return f"high part(s) {shown} have no UVs for their texture: there the {what} is the {instead} instead"


def texels(s, state):
    """(material index, sample indices, (C, n) texels) per textured material of the hits in ``s``."""
    from meshbake.mesh.uv_transform import lookup

    single, mat = state.get("single_material"), None
    at, seen = s.shared.setdefault("texcoords", {}), s.shared.setdefault("texels", {})
    where = s.shared.setdefault("texel_coordinates", {})
    for i, (sampler, k, matrix, missing) in state["textures"].items():  # few materials
        if single is not None and missing is None:  # one material everywhere: no per-hit test
            if i != single:
                continue
            whole, on = True, slice(None)
        else:
            mat = state["face_material"][s.face] if mat is None else mat
            hit = mat == i
            if missing is not None:
                hit &= ~missing[s.face]
            whole = bool(hit.all())
            on = slice(None) if whole else np.flatnonzero(hit)
            if not whole and not len(on):
                continue
        key = (i, id(sampler), k, id(matrix))
        if key not in seen:
            if k not in at:  # float32 corner table: a third of the time of Samples.interpolate; every set at once
                at.update((int(name[2:]), uv) for name, uv in state["uv_table"].at(s.face, s.bary).items())
            seen[key] = lookup(sampler, k, matrix, lambda k: at[k] if whole else at[k][:, on],
                               shared=where.setdefault(i, {}))
        yield i, on, seen[key]


def everywhere(found, factors) -> np.ndarray | None:
    """The material's factor (``factors``: (materials, C)) x its texels, (C, N) C-ordered, when one textured
    material covers every hit of the band (``texels`` gave one entry over ``slice(None)``), else None: the
    map then starts from its per-material values."""
    if len(found) != 1 or not isinstance(found[0][1], slice):
        return None
    material, _, values = found[0]
    factor = np.asarray(factors, dtype=np.float64)[material]
    values = values[:len(factor)]
    return np.multiply(factor[:, None], values, out=np.empty(values.shape))
