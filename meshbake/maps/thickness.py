"""Thickness: ``{stem}_thickness.png``, 16-bit grayscale, range in object units beside it.

Contract
- Per sample, from just below the hit on the high (lifted along minus its
  geometric normal): ``thickness_rays`` cosine-weighted directions around
  -n (:mod:`meshbake.maps.hemisphere`, spread over the texel's samples), the
  distance to the next high surface (either facing) up to
  ``thickness_distance`` D (default: the high's bounding-box diagonal), a ray
  that escapes counting D; the sample's value is the mean distance. For a slab
  of thickness h (h <= D) this is 2h - h^2 / D: a cosine-weighted direction at
  angle theta from -n travels h / cos(theta).
- A texel is the mean of its samples, background 0, in ``BakeResult.maps`` in
  object units; written normalised to [0, 1] over the baked texels with
  ``meshbake:thickness_min`` / ``meshbake:thickness_max`` text chunks and the
  report's ``maps.thickness.min/max``.
"""

from __future__ import annotations

from .ao import LIFT
from .hemisphere import directions, per_sample_sum, ray_counts, rays_per_sample, sample_chunks
from .spec import MapSpec, range_image, range_report, raw


def sample(s):
    import numpy as np

    from meshbake.mesh.interp import rows

    st = s.settings
    rays, k = st.option("thickness_rays"), st.samples
    reach = st.option("thickness_distance") or s.scene.diagonal
    m, lift = rays_per_sample(rays, k), LIFT * s.scene.diagonal
    out = np.empty(len(s))
    for sl in sample_chunks(len(s), m):
        inward = -s.geometric_normal[:, sl]
        d, owner = directions(-s.high_normal[:, sl], inward, s.texel[sl], s.stratum[sl], rays, k, salt=1)
        origin = (s.position[:, sl] + lift * inward).T.astype(np.float32)
        origin = np.repeat(origin, m, axis=0) if owner is None else rows(origin, owner)
        hits = s.occluders.intersect(origin, d, reach, keep_backfaces=True, threads=1)
        length = np.where(hits.hit, hits.t, reach)
        count = sl.stop - sl.start
        out[sl] = per_sample_sum(length, owner, count) / ray_counts(owner, count, m)
        s.count("thickness", len(d))
    return out[None]


def image(result, m, convention=None):
    info = result.report["maps"]["thickness"]
    img, text = range_image(m, info["min"], info["max"], "thickness")
    return img, 16, text


MAP = MapSpec(name="thickness", suffix="_thickness.png", channels=1, combine="mean", background=0.0,
              sample=sample, image=image, needs=frozenset({"high_normal", "position", "rays"}),
              report=range_report, accumulate="float64",
              rays=lambda settings: settings.option("thickness_rays"), exr=raw)
