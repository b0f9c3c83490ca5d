"""The curvature map: ``{stem}_curvature.png``, 16-bit grayscale.

Contract
- kappa: the high's mean curvature at the hit, in 1 / object units, positive
  where the surface is convex (a sphere of radius R with outward normals has
  kappa = 1 / R, a bump's top is positive). Estimated once per bake from the
  high's unit vertex normals n_i and positions p_i: per triangle the shape
  operator S with S e = dn along its edges (e = p_j - p_0, dn = n_j - n_0),
  kappa = trace(S) / 2 = trace(G^-1 M) / 2 with the Gram matrix
  G_ij = e_i . e_j and M_ij = e_i . dn_j; then area-weighted onto the
  vertices (pooled per position) and interpolated at the hit by its
  barycentrics (so it is continuous across the high's faces). Exact for a
  sphere whose normals are exact.
- A texel is the mean of its samples, background 0; ``BakeResult.maps`` holds
  kappa. Written as 0.5 + 0.5 * kappa / K, clipped to [0, 1], with K =
  ``curvature_range`` (``--curvature-range K``) or by default the 99th
  percentile of |kappa| over the baked texels (1 when that is 0, a flat
  bake); K in the text chunk ``meshbake:curvature_range`` and the report
  (``maps.curvature``: range, range_source, min, max).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .spec import MapSpec, raw

if TYPE_CHECKING:  # annotations only: imported where used, not at start-up
    import numpy as np


def face_curvature(vertices, faces, normals) -> np.ndarray:
    """(F,) mean curvature of each triangle from its corners' positions and unit normals."""
    import numpy as np

    p, n = vertices[faces], normals[faces]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    d1, d2 = n[:, 1] - n[:, 0], n[:, 2] - n[:, 0]
    g11, g12, g22 = (e1 * e1).sum(1), (e1 * e2).sum(1), (e2 * e2).sum(1)
    m11, m12, m21, m22 = (e1 * d1).sum(1), (e1 * d2).sum(1), (e2 * d1).sum(1), (e2 * d2).sum(1)
    det = g11 * g22 - g12 * g12
    # trace(G^-1 M) with G^-1 = [[g22, -g12], [-g12, g11]] / det
    trace = (g22 * m11 - g12 * (m21 + m12) + g11 * m22) / np.where(det > 0, det, 1.0)
    return np.where(det > 0, 0.5 * trace, 0.0)


def vertex_curvature(vertices, faces, normals) -> np.ndarray:
    """(V,) area-weighted mean of the faces' curvature around each vertex position."""
    import numpy as np

    from meshbake.mesh.interp import normalised
    from meshbake.mesh.normals import position_groups

    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    n = normalised(np.asarray(normals, dtype=np.float64), axis=-1)
    kappa = face_curvature(v, f, n)
    area = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    group = position_groups(v)
    size = int(group.max()) + 1
    g = group[f].reshape(-1)
    num = np.bincount(g, np.repeat(kappa * area, 3), size)
    den = np.bincount(g, np.repeat(area, 3), size)
    return (num / np.where(den > 0, den, 1.0))[group]


def prepare(high, settings, warn):
    return {"kappa": vertex_curvature(high.vertices, high.faces, high.vertex_normals)[:, None],
            "range": settings.option("curvature_range")}


def sample(s):
    return s.interpolate(s.prepared["curvature"]["kappa"])


def report(values, valid, state):
    import numpy as np

    k = values[valid]
    given = state["range"] if state else None
    if given is not None:
        return {"range": float(given), "range_source": "user", "min": float(k.min()), "max": float(k.max())}
    p99 = float(np.percentile(np.abs(k), 99)) if k.size else 0.0
    return {"range": p99 if p99 > 0 else 1.0, "range_source": "p99", "min": float(k.min()), "max": float(k.max())}


def image(result, m, convention=None):
    import numpy as np

    k_range = result.report["maps"]["curvature"]["range"]
    return np.clip(0.5 + 0.5 * m / k_range, 0.0, 1.0), 16, {"meshbake:curvature_range": repr(float(k_range))}


MAP = MapSpec(name="curvature", suffix="_curvature.png", channels=1, combine="mean", background=0.0,
              sample=sample, image=image, report=report, accumulate="float64",
              prepare=prepare, exr=raw)
