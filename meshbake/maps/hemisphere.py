"""Cosine-weighted hemisphere rays for the maps that cast rays of their own (ao, bent_normal, thickness).

Contract
- ``directions(normal, geometric, texel, stratum, rays, samples)`` -> (dirs
  (M, 3) float32 unit vectors, owner (M,) index of the sample each ray
  belongs to, or None when every sample has ``rays_per_sample`` rays in
  order). ``normal`` (3, N) is the axis of each sample's hemisphere,
  ``geometric`` (3, N) the surface's geometric normal on the same side.
- The points are a Fibonacci rank-1 lattice of R = max(rays, samples) points
  per texel, x_i = (i + 1/2) / R, y_i = frac(i / phi), rotated per texel
  (Cranley-Patterson shift of x, a turn of the azimuth) by a hash of the
  texel index: fixed, so the result depends on neither the thread count nor
  the run, and neighbouring texels do not share their error pattern.
  At 128 rays it leaves about 4x less error than independent random
  directions (and less than a digitally shifted Sobol set, measured on
  occluders with closed-form answers).
- ``--samples k`` spreads the texel's R points over its k samples (sample j
  takes the points i = j (mod k)), so k samples cost R rays, not k R.
- Malley's method maps a point to a cosine-weighted direction:
  r = sqrt(x), azimuth 2 pi y, z = sqrt(1 - x) around ``normal``.
  A direction below the geometric surface (the interpolated normal leans
  away from the face's) is mirrored back above it, so a smooth high does not
  shadow itself at its facets.
- ``sample_chunks(n, rays_per_sample)``: slices of the N samples holding at
  most ~65k rays each, so a band's rays never all live at once.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # annotations only: imported where used, not at start-up
    import numpy as np

_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0  # 1 / phi
_CHUNK_RAYS = 1 << 16


def rays_per_sample(rays: int, samples: int) -> int:
    """Rays of the sample with the most (the texel's R points dealt over k samples)."""
    return -(-max(rays, samples) // samples)


def sample_chunks(n: int, per_sample: int):
    step = max(1, _CHUNK_RAYS // max(per_sample, 1))
    return [slice(a, min(n, a + step)) for a in range(0, n, step)]


def _lattice(count: int, samples: int, m: int):
    """(x, cos azimuth, sin azimuth, valid) of the points of each stratum: (samples, m) float32 tables."""
    import numpy as np

    index = np.arange(samples)[:, None] + samples * np.arange(m)[None, :]  # stratum j takes i = j (mod k)
    valid = index < count
    i = np.minimum(index, count - 1)
    x = (i + 0.5) / count
    azimuth = 2.0 * np.pi * np.mod(i * _GOLDEN, 1.0)
    return (*(a.astype(np.float32) for a in (x, np.cos(azimuth), np.sin(azimuth))), valid)


def _hash01(texel: np.ndarray, salt: int):
    """Two fixed uniform numbers in [0, 1) per texel (splitmix64)."""
    import numpy as np

    z = texel.astype(np.uint64) * np.uint64(2) + np.uint64(salt) + np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z ^= z >> np.uint64(31)
    u = (z >> np.uint64(40)).astype(np.float64) / float(1 << 24)
    v = ((z >> np.uint64(16)) & np.uint64(0xFFFFFF)).astype(np.float64) / float(1 << 24)
    return u.astype(np.float32), v


def _frame(n):
    """Two unit vectors completing n (3, N) to an orthonormal basis (Duff et al. 2017, branch-free)."""
    import numpy as np

    sign = np.where(n[2] >= 0, 1.0, -1.0).astype(n.dtype)
    a = -1.0 / (sign + n[2])
    b = n[0] * n[1] * a
    b1 = np.stack([1.0 + sign * n[0] * n[0] * a, sign * b, -sign * n[0]])
    b2 = np.stack([b, sign + n[1] * n[1] * a, -n[1]])
    return b1, b2


def directions(normal, geometric, texel, stratum, rays: int, samples: int, salt: int = 0, columns=None):
    """(dirs (M, 3), owner or None) of the samples' rays; see the module contract. ``salt`` varies the rotation;
    ``columns`` (an index into each sample's points, all by default) casts only those of each sample's points."""
    import numpy as np

    count = max(rays, samples)
    tables = _lattice(count, samples, rays_per_sample(rays, samples))
    if columns is not None:
        tables = tuple(t[:, columns] for t in tables)
    from meshbake.mesh.interp import rows

    x0, c0, s0, valid = (rows(table, stratum) for table in tables)  # (N, m) each
    m = x0.shape[1]
    shift, turn = _hash01(texel, salt)
    n = normal.astype(np.float32)
    b1, b2 = _frame(n)
    ct, st = np.cos(2 * np.pi * turn).astype(np.float32), np.sin(2 * np.pi * turn).astype(np.float32)
    t1, t2 = ct * b1 + st * b2, ct * b2 - st * b1  # the per-texel turn of the azimuth
    x = x0 + shift[:, None]
    x -= x >= 1.0
    r = np.sqrt(x)
    z = np.sqrt(np.maximum(np.subtract(1.0, x, out=x), 0.0, out=x), out=x)
    u, v = np.multiply(r, c0, out=c0), np.multiply(r, s0, out=s0)
    d = np.empty(x.shape + (3,), np.float32)
    for k in range(3):  # each component as (N, m) arithmetic: no (N, m, 3) temporaries
        dk = d[..., k]
        np.multiply(u, t1[k][:, None], out=dk)
        dk += v * t2[k][:, None]
        dk += z * n[k][:, None]
    # Below the geometric surface: mirror back above it (d.g = u t1.g + v t2.g + z n.g per sample).
    g = np.asarray(geometric, dtype=np.float32)
    gt1, gt2, gn = (np.einsum("ij,ij->j", a, g)[:, None] for a in (t1, t2, n))
    height = u * gt1
    height += v * gt2
    height += z * gn
    below = np.flatnonzero(height < 0)
    if len(below):
        flat = d.reshape(-1, 3)
        flat[below] -= (2.0 * height.ravel()[below])[:, None] * g.T[below // m]
    if valid.all():
        return d.reshape(-1, 3), None
    owner = np.broadcast_to(np.arange(len(texel))[:, None], valid.shape)[valid]
    return d[valid], owner


def per_sample_sum(values: np.ndarray, owner, n: int) -> np.ndarray:
    """Sum (M,) or (M, C) ray values into (N,) / (N, C) per sample (rays in order when owner is None)."""
    import numpy as np

    if owner is None:
        return values.reshape(n, -1, *values.shape[1:]).sum(axis=1)
    if values.ndim == 1:
        return np.bincount(owner, weights=values, minlength=n)
    return np.stack([np.bincount(owner, weights=values[:, k], minlength=n) for k in range(values.shape[1])], 1)


def ray_counts(owner, n: int, per_sample: int) -> np.ndarray:
    import numpy as np

    return np.full(n, per_sample) if owner is None else np.bincount(owner, minlength=n)
