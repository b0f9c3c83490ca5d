"""The emissive map: ``{stem}_emissive.png``, 8-bit sRGB RGB (32-bit float EXR with ``--format exr``).

Contract
- At each hit, the hit face's material's ``emissive`` (glTF's emissiveFactor
  x ``KHR_materials_emissive_strength``, MTL ``Ke``) x its emissive texture
  (sRGB, decoded to linear; glTF's emissiveTexture, MTL ``map_Ke``) where it
  has one and the hit has its UVs, sampled by :mod:`meshbake.maps.textures`.
- ``BakeResult.maps["emissive"]``: (H, W, 3) linear, the mean of a texel's
  samples; background 0. The PNG clips to [0, 1] and is sRGB-encoded (an
  sRGB chunk: it is colour); the EXR keeps the values (a strength > 1
  survives). The GLB's emissiveTexture with emissiveFactor [1, 1, 1]: the
  map holds the product.
"""

from __future__ import annotations

from .spec import MapSpec, raw


def prepare(high, settings, warn):
    from .textures import prepare_slot

    return prepare_slot(high, "emissive", "emissive", warn)


def sample(s):
    import numpy as np

    from meshbake.mesh.interp import rows

    from .textures import everywhere, texels

    st = s.prepared["emissive"]
    factor = np.array([m.emissive for m in st["materials"]], dtype=np.float64)
    found = list(texels(s, st))
    one = everywhere(found, factor)
    if one is not None:
        return one
    out = rows(factor, st["face_material"][s.face]).T.copy()  # (3, N)
    for i, on, values in found:
        out[:, on] = factor[i][:, None] * values[:3]
    return out


def report(values, valid, state):
    return {"fallback": state["fallback"]} if state and state["fallback"] else {}


def image(result, m, convention=None):
    from meshbake.io.texture import srgb_8bit

    return srgb_8bit(m), 8, None


MAP = MapSpec(name="emissive", suffix="_emissive.png", channels=3, combine="mean", background=(0.0, 0.0, 0.0),
              sample=sample, image=image, report=report, gltf_slot="emissiveTexture", prepare=prepare, srgb=True,
              exr=raw, slots=("emissive",))
