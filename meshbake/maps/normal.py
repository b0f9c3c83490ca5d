"""The tangent-space normal map: ``{stem}_normal.png``.

The high's interpolated normal (perturbed by its normal texture,
:mod:`meshbake.maps.shading`) in the low's per-sample tangent frame
(:func:`meshbake.mesh.encode.to_tangent_space`), normalised mean over a texel's
samples; background (0, 0, 1); RGB at ``--bit-depth`` in ``--normal-convention``;
the GLB's normalTexture (always OpenGL, glTF's convention).
"""

from __future__ import annotations

from .spec import MapSpec


def sample(s):
    return s.to_tangent(s.shading_normal)


def image(result, m, convention=None):
    from meshbake.mesh.encode import vectors_to_rgb

    return vectors_to_rgb(m, convention or result.settings.normal_convention), result.settings.bit_depth, None


def raw_vectors(result, m, convention=None):
    """Unit vectors in the map's convention (``--format exr``): DirectX's green is -B."""
    import numpy as np

    v = np.array(m, dtype=np.float32)
    if (convention or result.settings.normal_convention) == "directx":
        v[..., 1] *= -1
    return v


MAP = MapSpec(name="normal", suffix="_normal.png", channels=3,
              combine="normalised", background=(0.0, 0.0, 1.0), sample=sample, image=image,
              needs=frozenset({"high_normal", "frame", "shading"}), gltf_slot="normalTexture", exr=raw_vectors)
