"""Ambient occlusion: ``{stem}_ao.png``, grayscale, 1 = unoccluded.

Contract
- Per sample, at the hit on the high with interpolated normal n: ``ao_rays``
  cosine-weighted directions around n (:mod:`meshbake.maps.hemisphere`; the
  texel's rays are spread over its samples), from the hit lifted along the
  high's geometric normal so the surface does not occlude itself. AO = the
  fraction that meet no high face, front or back, within ``ao_distance``
  (default unlimited): Embree's occlusion query. A texel is the mean of its
  samples. Written at ``--bit-depth``; the GLB's occlusionTexture (glTF reads
  its red channel); background 1.
- :func:`hemisphere_rays` is shared with the bent normal map: with both
  asked, the same rays make both.
"""

from __future__ import annotations

from .hemisphere import directions, per_sample_sum, ray_counts, rays_per_sample, sample_chunks
from .spec import MapSpec, raw

LIFT = 1e-5  # ray origins leave the surface by this fraction of the high's diagonal
UNLIMITED = 3.4028234663852886e38  # float32's largest value: Embree's tfar for "no limit"
NEEDS = frozenset({"high_normal", "position", "rays"})


def hemisphere_rays(s) -> tuple:
    """(unoccluded fraction (N,), mean of the unoccluded directions (N, 3) or None) per sample, cast once."""
    import numpy as np

    if "ao" in s.shared:
        return s.shared["ao"]
    st = s.settings
    rays, k = st.option("ao_rays"), st.samples
    reach = st.option("ao_distance") or UNLIMITED
    want_bent = "bent_normal" in st.maps
    m, lift = rays_per_sample(rays, k), LIFT * s.scene.diagonal
    fraction = np.empty(len(s))
    bent = np.empty((len(s), 3)) if want_bent else None
    for sl in sample_chunks(len(s), m):
        ng = s.geometric_normal[:, sl]
        d, owner = directions(s.high_normal[:, sl], ng, s.texel[sl], s.stratum[sl], rays, k)
        origin = (s.position[:, sl] + lift * ng).T.astype(np.float32)
        origin = np.repeat(origin, m, axis=0) if owner is None else origin[owner]
        free = ~s.occluders.occluded(origin, d, reach, threads=1)
        count = sl.stop - sl.start
        fraction[sl] = per_sample_sum(free.astype(np.float32), owner, count) / ray_counts(owner, count, m)
        if want_bent:
            bent[sl] = _bent_mean(d, free, owner, s.high_normal[:, sl], fraction[sl], m)
        s.count("ao", len(d))
    s.shared["ao"] = fraction, bent
    return s.shared["ao"]


def _bent_mean(d, free, owner, normal, fraction, m):
    """Mean of the unoccluded directions per ray of each sample (N, 3), with a control variate.

    The mean of all of a sample's directions is known exactly, 2/3 n for cosine weighting; the
    lattice's error in it (the points' own imbalance) is taken off in proportion to the open
    fraction: an open surface gets exactly its normal, a half-open one half the correction.
    """
    count = len(fraction)
    rays = ray_counts(owner, count, m)[:, None]  # per ray, so samples with fewer rays weigh the same
    free_mean = per_sample_sum(d * free[:, None], owner, count) / rays
    lattice_error = per_sample_sum(d, owner, count) / rays - (2.0 / 3.0) * normal.T
    return free_mean - fraction[:, None] * lattice_error


def ao_rays(settings) -> int:
    return settings.option("ao_rays")


def sample(s):
    return hemisphere_rays(s)[0][None]


def image(result, m, convention=None):
    return m, result.settings.bit_depth, None


MAP = MapSpec(name="ao", suffix="_ao.png",
              channels=1, combine="mean", background=1.0, sample=sample, image=image, needs=NEEDS,
              gltf_slot="occlusionTexture", rays=ao_rays, exr=raw)
