"""Bent normals: ``{stem}_bent_normal.png``, tangent space like ``{stem}_normal.png``.

Per sample, the normalised mean of the unoccluded AO directions (the same
cosine-weighted rays as :mod:`meshbake.maps.ao`, cast once when both are
asked; ``ao_rays`` and ``ao_distance`` apply), or the high's normal where
every ray is blocked; then into the low's tangent frame exactly as the
normal map (same frame, convention, bit depth); a texel is the normalised
sum over its samples' rays. Where nothing occludes it is the high's normal.
With the high's normal texture (:mod:`meshbake.maps.shading`) the bent
direction is turned by the rotation that takes the high's interpolated normal
to its perturbed one (and a fully blocked sample is the perturbed normal): the
frame of the bent normal is the shading normal's.
"""

from __future__ import annotations

from . import normal
from .ao import NEEDS, ao_rays, hemisphere_rays
from .spec import MapSpec


def sample(s):
    import numpy as np

    from meshbake.mesh.interp import dot

    bent = hemisphere_rays(s)[1].T
    length = np.sqrt(dot(bent, bent))
    blocked = ~(length > 0)
    if s.shading_normal is not s.high_normal:
        bent = _turned(bent, s.high_normal, s.shading_normal)
    bent[:, blocked] = s.shading_normal[:, blocked]
    # Unit tangent-space vectors scaled back to the mean's length: the texel then sums its rays'
    # directions, not its samples' unit vectors (a ray's twin may belong to another sample).
    return s.to_tangent(bent) * np.where(blocked, 1e-6, length)


MAP = MapSpec(name="bent_normal",
              suffix="_bent_normal.png", channels=3, combine="normalised", background=(0.0, 0.0, 1.0),
              sample=sample, image=normal.image, needs=NEEDS | {"frame", "shading"},
              rays=ao_rays, exr=normal.raw_vectors)


def _turned(v, a, b):
    """(3, N) ``v`` through the shortest rotation taking unit ``a`` to unit ``b`` (Rodrigues, per column)."""
    import numpy as np

    from meshbake.mesh.interp import cross, dot

    k, c = cross(a, b), dot(a, b)
    kv = cross(k, v)
    return v + kv + cross(k, kv) / np.maximum(1.0 + c, 1e-12)
