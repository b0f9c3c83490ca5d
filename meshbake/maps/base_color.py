"""The base-colour map: ``{stem}_base_color.png``, 8-bit sRGB RGBA.

Contract
- At each hit, the high's colour (:mod:`meshbake.io.surface`): where the hit
  face's material has a base-colour texture, the texture sampled bilinearly
  (texel centres at (i + 0.5) / size, filtered in linear light) at the hit's
  interpolated UV, wrapped per axis as its sampler says (repeat, clamp or
  mirror), times the material's colour factor; where it has none, the high's
  vertex colours interpolated by the hit's barycentrics (times the factor);
  else the material's colour factor.
- Textures are read through :func:`meshbake.mesh.uv_transform.lookup`: the UV set
  the material names (``texcoord``; set 0 is the mesh's UVs unless the
  surface holds the raw set, see :mod:`meshbake.io.gltf_read`) through its
  ``uv_matrix`` (KHR_texture_transform).
- A high without the UV set a textured material reads: a warning (in the
  report's warnings and ``maps.base_color.fallback``), and those faces take
  their vertex or material colour. The same, per face, where only some parts
  lack it (``mesh.metadata["uv_missing"]`` for set 0): the warning names the
  first few such parts (given only when a textured material is on them).
  A texture that cannot be read, or a required material extension meshbake
  does not implement (:func:`meshbake.io.surface.check_required`), is an
  ``InputError``, before any ray is cast.
- ``BakeResult.maps["base_color"]``: (H, W, 4) linear RGBA, the mean of a
  texel's samples; background (0, 0, 0, 1). Written as 8-bit RGBA, colour
  sRGB-encoded with an sRGB chunk (it is colour, not data), alpha linear
  (1 where no texture has alpha). The GLB's ``baseColorTexture``. Stays PNG
  with ``--format exr``.
"""

from __future__ import annotations

from .spec import MapSpec


def prepare(high, settings, warn):
    import numpy as np

    from meshbake.io.surface import check_required, surface_of

    surface = surface_of(high)
    check_required(surface)
    warn.extend(surface.problems)
    sets, missing = _uv_sets(high, surface)
    textured = [i for i, m in enumerate(surface.materials) if m.texture_source is not None]
    notes = [_no_set(surface, textured, sets)] + [_missing_parts(high, surface, textured, missing)]
    textured = [i for i in textured if surface.materials[i].texcoord in sets]
    fallback = "; ".join(n for n in notes if n) or None
    warn.extend(n for n in notes if n)
    textures = {}
    for i in textured:
        m = surface.materials[i]
        textures[i] = (m.texture(), m.wrap, m.texcoord, m.uv_matrix, missing.get(m.texcoord))
    return {"face_material": surface.face_material, "colors": surface.colors, "sets": sets, "fallback": fallback,
            "factor": np.array([m.color for m in surface.materials], dtype=np.float64), "textures": textures}


def _uv_sets(high, surface) -> tuple:
    """({set: (V, 2) UVs}, {set: (F,) bool no-such-UVs or absent}) the textures of ``high`` may read."""
    import numpy as np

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


def _no_set(surface, textured, sets):
    lost = [i for i in textured if surface.materials[i].texcoord not in sets]
    if not lost:
        return None
    names = ", ".join(repr(surface.materials[i].name) for i in lost)
    what = "no UVs" if all(surface.materials[i].texcoord == 0 for i in lost) else "not the UV sets they read"
    return (f"the high has {what}: base colour of textured material(s) {names} is their "
            f"{'vertex' if surface.colors is not None else 'material'} colour instead")


def _missing_parts(high, surface, textured, missing):
    import numpy as np

    from meshbake.io.parts import face_parts

    on = [i for i in textured if surface.materials[i].texcoord in missing]
    if not on:
        return None
    faces = np.zeros(len(surface.face_material), bool)
    for i in on:
        faces |= missing[surface.materials[i].texcoord] & (surface.face_material == i)
    if not faces.any():
        return None
    labels, names = face_parts(high)
    parts = [names[j] or "(unnamed)" for j in np.unique(labels[faces])]
    shown = ", ".join(repr(p) for p in parts[:3]) + (f" and {len(parts) - 3} more" if len(parts) > 3 else "")
    return (f"high part(s) {shown} have no UVs for their texture: there the base colour is the "
            f"{'vertex' if surface.colors is not None else 'material'} colour instead")


def sample(s):
    import numpy as np

    from meshbake.mesh.uv_transform import lookup

    st = s.prepared["base_color"]
    mat = st["face_material"][s.face]
    out = st["factor"][mat].T.copy()  # (4, N)
    if st["colors"] is not None:
        out *= s.interpolate(st["colors"])
    at = {}
    for i, (texture, wrap, k, matrix, missing) in st["textures"].items():  # one pass per textured material: few
        hit = mat == i
        if missing is not None:
            hit &= ~missing[s.face]
        on = np.flatnonzero(hit)
        if len(on):
            if k not in at:
                at[k] = s.interpolate(st["sets"][k])
            out[:, on] = st["factor"][i][:, None] * lookup(texture, wrap, k, matrix, lambda k: at[k][:, on])
    return out


def report(values, valid, state):
    return {"fallback": state["fallback"]} if state and state["fallback"] else {}


def image(result, m, convention=None):
    import numpy as np

    from meshbake.io.surface import linear_to_srgb

    out = np.empty(m.shape[:2] + (4,), dtype=np.float64)
    out[..., :3] = linear_to_srgb(m[..., :3])
    out[..., 3] = np.clip(m[..., 3], 0.0, 1.0)
    return out, 8, None


MAP = MapSpec(name="base_color",
              suffix="_base_color.png", channels=4, combine="mean", background=(0.0, 0.0, 0.0, 1.0), sample=sample,
              image=image, report=report, gltf_slot="baseColorTexture", accumulate="float64", prepare=prepare,
              srgb=True)
