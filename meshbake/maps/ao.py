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
- Adaptive (from :data:`PROBE_FROM` rays per texel): the rays are cast in
  two passes. The probe is about :data:`PROBE_RAYS` of the texel's rays,
  whatever their count: every ``probe_step``-th of each sample's lattice
  points (a stratified subset: 12 of 80, of 112 or of 160 rays). A texel where no
  probe ray of it, nor of any texel within :data:`OPEN_RADIUS` texels (in
  its band of rows), met the high is open: AO 1, bent normal the normal,
  and the rest is not cast. Everywhere else the rest is cast, and the texel
  is what the one-pass bake gives (the same rays, summed in another order).
  ``map_rays`` in the report counts the rays cast.
"""

from __future__ import annotations

from .hemisphere import directions, per_sample_sum, ray_counts, rays_per_sample, sample_chunks
from .spec import MapSpec, raw

LIFT = 1e-5  # ray origins leave the surface by this fraction of the high's diagonal
UNLIMITED = 3.4028234663852886e38  # float32's largest value: Embree's tfar for "no limit"
NEEDS = frozenset({"high_normal", "position", "rays"})
# Adaptive rays (see the contract). The neighbourhood guards against a faint occluder that all of one texel's
# probe rays miss: 25 texels' probes (about 300 rays) must all miss it.
PROBE_RAYS = 12  # per texel, spread over its samples: an open surface costs these, however many rays are asked
PROBE_FROM = 40  # fewer rays per texel: one pass
OPEN_RADIUS = 2


def hemisphere_rays(s) -> tuple:
    """(unoccluded fraction (N,), mean of the unoccluded directions (N, 3) or None) per sample, cast once."""
    import numpy as np

    if "ao" in s.shared:
        return s.shared["ao"]
    st = s.settings
    rays, k = st.option("ao_rays"), st.samples
    m = rays_per_sample(rays, k)
    sums = _Sums(len(s), "bent_normal" in st.maps)
    probe = np.arange(0, m, probe_step(m, k)) if max(rays, k) >= PROBE_FROM else None
    if probe is None:
        _cast(s, sums, slice(None), None)
    else:  # the probe's points first; the rest only where some probe ray of the texel or a neighbour met the high
        _cast(s, sums, slice(None), probe)
        full = np.flatnonzero(_near_blocked(s.texel, sums.free < sums.rays, st.size[0]))
        if len(full):
            _cast(s, sums, full, np.setdiff1d(np.arange(m), probe))
    fraction = sums.free / sums.rays
    bent = None
    if sums.d is not None:
        # The mean of all of a sample's directions is known exactly, 2/3 n for cosine weighting; the lattice's
        # error in it (the points' own imbalance) is taken off in proportion to the open fraction: an open
        # surface gets exactly its normal, a half-open one half the correction.
        rays_ = sums.rays[:, None]
        bent = sums.free_d / rays_ - fraction[:, None] * (sums.d / rays_ - (2.0 / 3.0) * s.high_normal.T)
    s.shared["ao"] = fraction, bent
    return s.shared["ao"]


def probe_step(per_sample: int, samples: int) -> int:
    """The stride through each sample's ``per_sample`` lattice points that gives the texel's ``samples`` samples
    about :data:`PROBE_RAYS` probe rays between them."""
    return max(1, -(-per_sample // -(-PROBE_RAYS // samples)))


class _Sums:
    """Per sample: rays cast, rays that met nothing, and (for bent normals) the sums of their directions."""

    def __init__(self, n, want_bent):
        import numpy as np

        self.rays, self.free = np.zeros(n), np.zeros(n)
        self.d = np.zeros((n, 3)) if want_bent else None
        self.free_d = np.zeros((n, 3)) if want_bent else None


def _cast(s, sums, which, columns):
    """Cast the points ``columns`` (all when None) of the samples ``which`` and add them to ``sums``."""
    import numpy as np

    from meshbake.mesh.interp import rows

    st = s.settings
    rays, k = st.option("ao_rays"), st.samples
    reach = st.option("ao_distance") or UNLIMITED
    lift = LIFT * s.scene.diagonal
    index = np.arange(len(s))[which]
    m = rays_per_sample(rays, k) if columns is None else len(columns)
    for sl in sample_chunks(len(index), m):
        at = index[sl]
        ng = s.geometric_normal[:, at]
        d, owner = directions(s.high_normal[:, at], ng, s.texel[at], s.stratum[at], rays, k, columns=columns)
        origin = (s.position[:, at] + lift * ng).T.astype(np.float32)
        origin = np.repeat(origin, m, axis=0) if owner is None else rows(origin, owner)
        free = ~s.occluders.occluded(origin, d, reach, threads=1)
        count = len(at)
        sums.rays[at] += ray_counts(owner, count, m)
        sums.free[at] += per_sample_sum(free.astype(np.float32), owner, count)
        if sums.d is not None:
            sums.d[at] += per_sample_sum(d, owner, count)
            sums.free_d[at] += per_sample_sum(d * free[:, None], owner, count)
        s.count("ao", len(d))


def _near_blocked(texel, blocked, width):
    """(N,) bool per sample: some sample of its texel or of a texel within OPEN_RADIUS had a blocked probe ray."""
    import numpy as np
    from scipy import ndimage

    row, col = texel // width, texel % width
    r0 = int(row.min()) if len(row) else 0
    grid = np.zeros((int(row.max(initial=r0)) - r0 + 1, width), dtype=bool)
    grid[row[blocked] - r0, col[blocked]] = True
    side = 2 * OPEN_RADIUS + 1
    grid = ndimage.maximum_filter(grid, size=side, mode="constant")
    return grid[row - r0, col]


def ao_rays(settings) -> int:
    return settings.option("ao_rays")


def sample(s):
    return hemisphere_rays(s)[0][None]


def image(result, m, convention=None):
    return m, result.settings.bit_depth, None


MAP = MapSpec(name="ao", suffix="_ao.png",
              channels=1, combine="mean", background=1.0, sample=sample, image=image, needs=NEEDS,
              gltf_slot="occlusionTexture", rays=ao_rays, exr=raw)
