"""Where bake rays start and where they go.

Contract
- Ray normals (``ray_normals``): "averaged" (default) pools the low's vertex
  normals over all vertices that share a position, so rays on both sides of
  a hard edge or a UV seam leave in the same direction and the bake has no
  gaps; "mesh" uses the low's vertex normals as they are.
- Without a cage: a sample at low point p with unit ray normal n starts at
  p + d n and runs along -n for up to 2 d (d = ray distance), so it finds
  high surface up to d outside and d inside the low.
- With a cage (same topology as the low): the ray starts at the cage point
  at the same face and barycentrics and runs toward p, on to as far beyond
  p as the cage is in front of it.
- The second try for a missed ray: from p along +n and along -n, up to 2 d
  each way, nearest (front-facing) hit wins.
- Height = signed distance from p to the hit measured along n.
- Auto ray distance: rays from a few thousand points on the low along +n
  and -n find the nearest high surface (any facing); d is 1.25 times the
  99.9th percentile of those distances, at least 0.1 % of the low's
  bounding-box diagonal. It is reported, so a user can pin it with
  ``ray_distance`` when the auto value is too short or too long.
"""

from __future__ import annotations

import numpy as np

from .encode import interpolate, normalise
from .load import average_by_position

RAY_NORMAL_MODES = ("averaged", "mesh")


def ray_normals(mesh, mode: str = "averaged") -> np.ndarray:
    if mode not in RAY_NORMAL_MODES:
        raise ValueError(f"ray normals must be one of {RAY_NORMAL_MODES}, got {mode!r}")
    normals = np.asarray(mesh.vertex_normals, dtype=np.float64)
    if mode == "mesh":
        return normals
    return average_by_position(np.asarray(mesh.vertices), np.arange(len(normals)), normals)


def _probe_points(low, normals, count: int, rng):
    """Points spread over the low (vertices and random surface points) and their ray normals."""
    faces = np.asarray(low.faces)
    area = np.asarray(low.area_faces, dtype=np.float64)
    prob = area / area.sum() if area.sum() > 0 else None
    face = rng.choice(len(faces), size=count, p=prob)
    r = rng.random((count, 2))
    flip = r.sum(axis=1) > 1
    r[flip] = 1 - r[flip]
    bary = np.column_stack([1 - r.sum(axis=1), r])
    corners_p = np.asarray(low.vertices)[faces]
    corners_n = normals[faces]
    p = np.concatenate([interpolate(corners_p, face, bary), np.asarray(low.vertices)])
    n = np.concatenate([interpolate(corners_n, face, bary), normals])
    return p, normalise(n)


def auto_ray_distance(scene, low, normals, count: int = 4000, threads=None, seed: int = 0):
    """(distance, fraction of probes that found the high) for the ray setup above."""
    rng = np.random.default_rng(seed)
    p, n = _probe_points(low, normals, count, rng)
    diag = float(np.linalg.norm(np.ptp(np.concatenate([np.asarray(low.vertices), scene.vertices]), axis=0)))
    reach = 0.25 * diag
    best = np.full(len(p), np.inf)
    for sign in (1.0, -1.0):
        hits = scene.intersect(p, sign * n, reach, keep_backfaces=True, threads=threads)
        best = np.where(hits.hit, np.minimum(best, hits.t), best)
    found = np.isfinite(best)
    floor = 1e-3 * float(np.linalg.norm(np.ptp(np.asarray(low.vertices), axis=0)))
    if not found.any():
        return max(floor, 0.01 * diag), 0.0
    d = 1.25 * float(np.quantile(best[found], 0.999))
    return max(d, floor), float(found.mean())


class RaySetup:
    """Builds the rays of a batch of samples (see the module contract)."""

    def __init__(self, low, normals, distance: float, cage=None):
        faces = np.asarray(low.faces)
        self.corner_p = np.asarray(low.vertices, dtype=np.float64)[faces]
        self.corner_n = np.asarray(normals, dtype=np.float64)[faces]
        self.corner_c = None if cage is None else np.asarray(cage.vertices, dtype=np.float64)[faces]
        self.distance = float(distance)

    def rays(self, face, bary):
        """(p, n, origins, directions, tmax) for samples on ``face`` at ``bary``."""
        p = interpolate(self.corner_p, face, bary)
        n = normalise(interpolate(self.corner_n, face, bary))
        if self.corner_c is None:
            d = self.distance
            return p, n, p + d * n, -n, np.full(len(p), 2.0 * d)
        c = interpolate(self.corner_c, face, bary)
        span = c - p
        length = np.linalg.norm(span, axis=1)
        flat = length <= 1e-12 * max(1.0, self.distance)
        direction = np.where(flat[:, None], -n, -span / np.where(flat, 1.0, length)[:, None])
        # Past p by as much as the cage is in front of it (or the ray distance at a pinch).
        reach = np.where(flat, self.distance, length)
        origin = np.where(flat[:, None], p + self.distance * n, c)
        return p, n, origin, direction, 2.0 * reach

    def second_try(self, scene, p, n, keep_backfaces, threads=None):
        """Nearest hit from p along +n and -n; returns Hits with t measured from p, and the sign."""
        reach = 2.0 * self.distance
        up = scene.intersect(p, n, reach, keep_backfaces=keep_backfaces, threads=threads)
        down = scene.intersect(p, -n, reach, keep_backfaces=keep_backfaces, threads=threads)
        t_up = np.where(up.hit, up.t, np.inf)
        t_down = np.where(down.hit, down.t, np.inf)
        use_up = t_up <= t_down
        face = np.where(use_up, up.face, down.face)
        bary = np.where(use_up[:, None], up.bary, down.bary)
        height = np.where(use_up, t_up, -t_down)
        return face, bary, height


def heights(p, n, origins, directions, t):
    """Signed distance from p to the hit origin + t dir, along n."""
    hit = origins + t[:, None] * directions
    return np.einsum("ij,ij->i", hit - p, n)
