"""The high's own occlusion: ``{stem}_occlusion_texture.png``, 8-bit linear grayscale, 1 = open.

Contract
- At each hit, ``1 + strength * (R - 1)`` of the hit face's material's
  occlusion texture (glTF's occlusionTexture, its red channel, with its
  ``strength``, so the map needs none), sampled by :mod:`meshbake.maps.textures`;
  1 where the material has none or the hit lacks its UVs.
- ``BakeResult.maps["occlusion_texture"]``: (H, W), the mean of a texel's
  samples; background 1. Stays PNG with ``--format exr``. The GLB's
  occlusionTexture: this map, ``ao``, or their product when both are baked
  (``--occlusion``, :mod:`meshbake.baking.material`).
"""

from __future__ import annotations

from .spec import MapSpec


def prepare(high, settings, warn):
    from .textures import prepare_slot

    return prepare_slot(high, "occlusion", "occlusion", warn)


def sample(s):
    import numpy as np

    from .textures import texels

    st = s.prepared["occlusion_texture"]
    strength = np.array([m.occlusion_strength for m in st["materials"]])
    out = np.ones((1, len(s)))
    for i, on, values in texels(s, st):
        out[:, on] = 1.0 + strength[i] * (values - 1.0)
    return out


def report(values, valid, state):
    return {"fallback": state["fallback"]} if state and state["fallback"] else {}


def image(result, m, convention=None):
    import numpy as np

    return np.clip(m, 0.0, 1.0), 8, None


MAP = MapSpec(name="occlusion_texture", suffix="_occlusion_texture.png", channels=1, combine="mean",
              background=1.0, sample=sample, image=image, report=report, gltf_slot="occlusionTexture",
              prepare=prepare, slots=("occlusion",))
