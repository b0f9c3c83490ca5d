"""The object-space normal map: ``{stem}_normal_object.png``.

The high's interpolated normal (perturbed by its normal texture,
:mod:`meshbake.maps.shading`) in the low's object coordinates, normalised
mean over a texel's samples; background (0, 0, 0) (mid grey); RGB
n * 0.5 + 0.5 at ``--bit-depth``.
"""

from __future__ import annotations

from .spec import MapSpec, raw


def sample(s):
    return s.shading_normal


def image(result, m, convention=None):
    from meshbake.mesh.encode import vectors_to_rgb

    return vectors_to_rgb(m, "opengl"), result.settings.bit_depth, None


MAP = MapSpec(name="object_normal", suffix="_normal_object.png", channels=3,
              combine="normalised", background=0.0, sample=sample, image=image,
              needs=frozenset({"high_normal", "shading"}), exr=raw)
