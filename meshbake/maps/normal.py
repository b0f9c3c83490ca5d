"""The tangent-space normal map: ``{stem}_normal.png``.

The high's interpolated normal in the low's per-sample tangent frame
(:func:`meshbake.encode.to_tangent_space`), normalised mean over a texel's
samples; background (0, 0, 1); RGB at ``--bit-depth`` in ``--normal-convention``;
the GLB's normalTexture (always OpenGL, glTF's convention).
"""

from __future__ import annotations

from ..encode import vectors_to_rgb
from .spec import MapSpec


def sample(s):
    return s.to_tangent(s.high_normal)


def image(result, m, convention=None):
    return vectors_to_rgb(m, convention or result.settings.normal_convention), result.settings.bit_depth, None


MAP = MapSpec(name="normal", help="tangent-space normal map", suffix="_normal.png", channels=3,
              combine="normalised", background=(0.0, 0.0, 1.0), sample=sample, image=image,
              needs=frozenset({"high_normal", "frame"}), gltf_slot="normalTexture")
