"""The base-colour map: ``{stem}_base_color.png``, 8-bit sRGB RGBA.

Contract
- At each hit, the high's colour (:mod:`meshbake.io.surface`): where the hit
  face's material has a base-colour texture, the texture sampled bilinearly
  (texel centres at (i + 0.5) / size, filtered in linear light) at the hit's
  interpolated UV, wrapped per axis as its sampler says (repeat, clamp or
  mirror), times the material's colour factor; where it has none, the high's
  vertex colours interpolated by the hit's barycentrics (times the factor);
  else the material's colour factor.
- A high without UVs whose materials have textures: a warning (in the
  report's warnings and ``maps.base_color.fallback``), and those faces take
  their vertex or material colour. A texture that cannot be read is an
  ``InputError`` naming the material and the path, before any ray is cast.
- ``BakeResult.maps["base_color"]``: (H, W, 4) linear RGBA, the mean of a
  texel's samples; background (0, 0, 0, 1). Written as 8-bit RGBA, colour
  sRGB-encoded with an sRGB chunk (it is colour, not data), alpha linear
  (1 where no texture has alpha). The GLB's ``baseColorTexture``. Stays PNG
  with ``--format exr``.
"""

from __future__ import annotations

import numpy as np

from meshbake.io.surface import linear_to_srgb, surface_of
from meshbake.mesh.interp import bilinear

from .spec import MapSpec


def prepare(high, settings, warn):
    surface = surface_of(high)
    warn.extend(surface.problems)
    uv = getattr(high.visual, "uv", None)
    uv = None if uv is None or len(uv) != len(high.vertices) else np.asarray(uv, dtype=np.float64)
    textured = [i for i, m in enumerate(surface.materials) if m.texture_source is not None]
    fallback = None
    if textured and uv is None:
        names = ", ".join(repr(surface.materials[i].name) for i in textured)
        fallback = (f"the high has no UVs: base colour of textured material(s) {names} is their "
                    f"{'vertex' if surface.colors is not None else 'material'} colour instead")
        warn.append(fallback)
        textured = []
    return {"face_material": surface.face_material, "colors": surface.colors, "uv": uv, "fallback": fallback,
            "factor": np.array([m.color for m in surface.materials], dtype=np.float64),
            "textures": {i: (surface.materials[i].texture(), surface.materials[i].wrap) for i in textured}}


def sample(s):
    st = s.prepared["base_color"]
    mat = st["face_material"][s.face]
    out = st["factor"][mat].T.copy()  # (4, N)
    if st["colors"] is not None:
        out *= s.interpolate(st["colors"])
    if st["textures"]:
        uv = s.interpolate(st["uv"])
        for i, (texture, wrap) in st["textures"].items():  # one pass per textured material: few
            on = np.flatnonzero(mat == i)
            if len(on):
                out[:, on] = st["factor"][i][:, None] * bilinear(texture, uv[:, on], wrap)
    return out


def report(values, valid, state):
    return {"fallback": state["fallback"]} if state and state["fallback"] else {}


def image(result, m, convention=None):
    out = np.empty(m.shape[:2] + (4,), dtype=np.float64)
    out[..., :3] = linear_to_srgb(m[..., :3])
    out[..., 3] = np.clip(m[..., 3], 0.0, 1.0)
    return out, 8, None


MAP = MapSpec(name="base_color", help="the high's base colour (texture, vertex colours or material), 8-bit sRGB RGBA",
              suffix="_base_color.png", channels=4, combine="mean", background=(0.0, 0.0, 0.0, 1.0), sample=sample,
              image=image, report=report, gltf_slot="baseColorTexture", accumulate=np.float64, prepare=prepare,
              srgb=True)
