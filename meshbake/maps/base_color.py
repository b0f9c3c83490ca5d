"""The base-colour map: ``{stem}_base_color.png``, 8-bit sRGB RGBA.

Contract
- At each hit, the high's colour (:mod:`meshbake.io.surface`): where the hit
  face's material has a base-colour texture, the texture sampled bilinearly
  (texel centres at (i + 0.5) / size, filtered in linear light) at the hit's
  interpolated UV, wrapped per axis as its sampler says (repeat, clamp or
  mirror), times the material's colour factor; where it has none, the high's
  vertex colours interpolated by the hit's barycentrics (times the factor);
  else the material's colour factor.
- Textures are read through :mod:`meshbake.maps.textures` (shared by every
  texture slot) and :func:`meshbake.mesh.uv_transform.lookup`: the UV set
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
  ``InputError``, before any band is cast.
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

    from meshbake.io.surface import surface_of

    from .textures import prepare_slot

    state = prepare_slot(high, "base_color", "base colour", warn, strict=False)
    state["colors"] = surface_of(high).colors
    state["factor"] = np.array([m.color for m in state["materials"]], dtype=np.float64)
    return state


def sample(s):
    from meshbake.mesh.interp import rows

    from .textures import everywhere, texels

    st = s.prepared["base_color"]
    found = list(texels(s, st))
    one = everywhere(found, st["factor"])
    if one is not None:
        return one
    out = rows(st["factor"], st["face_material"][s.face]).T.copy()  # (4, N)
    if st["colors"] is not None:
        out *= s.interpolate(st["colors"])
    for i, on, values in found:
        out[:, on] = st["factor"][i][:, None] * values
    return out


def report(values, valid, state):
    return {"fallback": state["fallback"]} if state and state["fallback"] else {}


def image(result, m, convention=None):
    import numpy as np

    from meshbake.io.texture import srgb_8bit

    out = np.empty(m.shape[:2] + (4,), dtype=np.float32)
    out[..., :3] = srgb_8bit(m[..., :3])
    out[..., 3] = np.clip(m[..., 3], 0.0, 1.0)
    return out, 8, None


MAP = MapSpec(name="base_color",
              suffix="_base_color.png", channels=4, combine="mean", background=(0.0, 0.0, 0.0, 1.0), sample=sample,
              image=image, report=report, gltf_slot="baseColorTexture", accumulate="float64", prepare=prepare,
              srgb=True, slots=("base_color",))
