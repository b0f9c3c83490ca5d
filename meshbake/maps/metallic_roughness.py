"""The metallic-roughness map: ``{stem}_metallic_roughness.png``, 8-bit linear RGB in glTF's packing.

Contract
- At each hit, the hit face's material (:mod:`meshbake.io.surface`):
  roughness = ``roughness`` factor x the roughness texture's channel (glTF's
  metallicRoughnessTexture G, MTL ``map_Pr`` R), metallic = ``metallic``
  factor x the metallic texture's (B, ``map_Pm`` R); the factors alone
  where there is no texture, or where the hit's part lacks the UVs. Sampled
  by :mod:`meshbake.maps.textures` (bilinear, the sampler's wraps, each
  texture's texCoord and KHR_texture_transform).
- ``BakeResult.maps["metallic_roughness"]``: (H, W, 3) = (1, roughness,
  metallic), the mean of a texel's samples, as written: R is 1 ("no
  occlusion"), so the file reads right as an ORM texture too; background
  (1, 1, 0). Linear 8-bit (data, not colour), stays PNG with ``--format
  exr``. The GLB's metallicRoughnessTexture (factors 1), packed with the
  occlusion into ``{stem}_orm.png`` when one is baked (:mod:`meshbake.baking.material`).
"""

from __future__ import annotations

from .spec import MapSpec


def prepare(high, settings, warn):
    from .textures import prepare_slot

    return {slot: prepare_slot(high, slot, f"{slot} (metallic-roughness)", warn) for slot in ("roughness", "metallic")}


def sample(s):
    import numpy as np

    from .textures import everywhere, texels

    st = s.prepared["metallic_roughness"]
    mat = None
    out = np.ones((3, len(s)))
    for row, slot in ((1, "roughness"), (2, "metallic")):
        factor = np.array([getattr(m, slot) for m in st[slot]["materials"]])
        found = list(texels(s, st[slot]))
        one = everywhere(found, factor[:, None])
        if one is not None:
            out[row] = one[0]
            continue
        mat = st[slot]["face_material"][s.face] if mat is None else mat
        out[row] = factor[mat]
        for _, on, values in found:
            out[row, on] *= values[0]
    return out


def report(values, valid, state):
    fallback = "; ".join(f for f in (state[k]["fallback"] for k in ("roughness", "metallic")) if f) if state else ""
    return {"fallback": fallback} if fallback else {}


def image(result, m, convention=None):
    import numpy as np

    return np.clip(m, 0.0, 1.0), 8, None


MAP = MapSpec(name="metallic_roughness", suffix="_metallic_roughness.png", channels=3, combine="mean",
              background=(1.0, 1.0, 0.0), sample=sample, image=image, report=report,
              gltf_slot="metallicRoughnessTexture", prepare=prepare, slots=("metallic", "roughness"), fixed=(0,))
