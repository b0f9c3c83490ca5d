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
  p as the cage is in front of it; n is then the ray's own direction
  (outward), so heights are measured along the ray and the second try goes
  along it (where the cage touches the low, the ray normal).
- A ray distance per low vertex (``vertex_distance``, from
  :mod:`meshbake.baking.reach`) is interpolated over each face and replaces d.
- Skew (``skew``, a :class:`meshbake.baking.skew.Skew`; not with a cage): n is
  the skewed direction instead (the face's own normal, bending to the averaged
  one near hard edges); heights are measured along it. ``auto`` reads it from
  a :class:`meshbake.baking.skew.SkewLattice` made here once (the ray normals
  then only interpolated where they are the frame's N).
- The second try for a missed ray: from p along +n and along -n, up to 2 d
  or a quarter of the low's bounding-box diagonal each way (whichever is
  longer), nearest hit wins. Outward (+n) a hit from behind counts: it means
  the high surface lies further out than d there (a spike taller than the
  ray distance), and its point and normal are the right answer; inward the
  back-face rule applies as for the first ray.
- Height = signed distance from p to the hit measured along n (with a cage:
  along the ray).
- A low face that is one of the high's own triangles (re-projection,
  :mod:`meshbake.baking.coincident`) casts no ray: its samples hit the same
  point of that triangle (``first_hits``), height 0.
- Auto ray distance: rays from a few thousand points on the low along +n
  and -n find the nearest high surface (any facing); d is 1.5 times the
  99th percentile of those distances, at least 0.1 % of the low's
  bounding-box diagonal. It is reported, so a user can pin it with
  ``ray_distance`` when the auto value is too short or too long.
"""

from __future__ import annotations

import numpy as np

from meshbake.mesh.interp import CornerTable, dot, normalised
from meshbake.mesh.normals import bounding_diagonal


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
    at = CornerTable(faces, p=low.vertices, n=normals).at(face, bary)
    p = np.concatenate([at["p"].T, np.asarray(low.vertices)])
    n = np.concatenate([at["n"].T, normals])
    return p, normalised(n, axis=-1)


def auto_ray_distance(scene, low, normals, count: int = 4000, threads=None, seed: int = 0):
    """(distance, fraction of probes that found the high) for the ray setup above."""
    rng = np.random.default_rng(seed)
    p, n = _probe_points(low, normals, count, rng)
    diag = bounding_diagonal(low.vertices, scene.bounds)  # the high's box: no pass over its vertices
    reach = 0.25 * diag
    best = np.full(len(p), np.inf)
    for sign in (1.0, -1.0):
        hits = scene.intersect(p, sign * n, reach, keep_backfaces=True, threads=threads)
        best = np.where(hits.hit, np.minimum(best, hits.t), best)
    found = np.isfinite(best)
    floor = 1e-3 * bounding_diagonal(low.vertices)
    if not found.any():
        return max(floor, 0.01 * diag), 0.0
    # The 99th percentile, not the max: a few far outliers (concave spots) would push every
    # ray start far out, where it can hit the wrong part; the second try covers them.
    d = 1.5 * float(np.quantile(best[found], 0.99))
    return max(d, floor), float(found.mean())


class RaySetup:
    """Builds the rays of a batch of samples (see the module contract).

    ``extra`` vertex attributes (name -> (V, C)) are interpolated in the same pass,
    so a band gathers its face corners once.
    """

    def __init__(self, low, normals, distance: float, cage=None, extra=None, coincident=None, vertex_distance=None,
                 skew=None):
        self.coincident = coincident  # meshbake.baking.coincident.Coincident: faces that take their own hit
        side, self.skew = None, None
        if skew is not None and cage is None:  # meshbake.baking.skew: a cage gives the directions itself
            from .skew import SkewLattice, side_normals

            side = side_normals(low, normals)
            if skew.segments is not None:  # auto: the directions made once on a lattice per face
                self.skew, side = SkewLattice(skew, low, normals, side), None
            else:
                self.skew = skew
        # With the lattice or a cage the ray normals are read only as the frame's N, and only when no extra
        # gives it (a cage's samples take them one by one where the cage touches the low).
        own_directions = (self.skew is not None and side is None) or cage is not None
        keep_n = not own_directions or (extra is not None and "N" not in extra)
        self.normals = CornerTable(low.faces, n=normals) if cage is not None and not keep_n else None
        self.table = CornerTable(low.faces, p=low.vertices, n=normals if keep_n else None,
                                 c=None if cage is None else cage.vertices, m=side, d=vertex_distance,
                                 **(extra or {}))
        self.has_cage = cage is not None
        # One distance, or one per low face (each bake group its own: meshbake.baking.groups).
        self.face_distance = None if np.ndim(distance) == 0 else np.asarray(distance, dtype=np.float64)
        self.distance = float(np.max(distance if vertex_distance is None else vertex_distance))
        # The second try reaches past the ray distance: misses are where d was too short.
        self.retry_reach = max(2.0 * self.distance, 0.25 * bounding_diagonal(low.vertices))

    def rays(self, face, bary) -> dict:
        """Channel-major p, n, origin, direction (3, N), tmax (N,) and the extras."""
        a = self.table.at(face, bary)
        if "n" in a:
            a.setdefault("N", a["n"])  # the unnormalised interpolation, as a viewer's N
            a["n"] = normalised(a["n"])
        if self.skew is not None:
            from .skew import skewed

            skewed(a, self.skew, face, bary)
        p, n = a["p"], a.get("n")
        d = self.distance if self.face_distance is None else self.face_distance[face]
        if "d" in a:  # a ray distance per low vertex (meshbake.baking.reach), interpolated
            d = a.pop("d")[0]
        if not self.has_cage:
            a["origin"], a["direction"] = p + d * n, -n
            a["tmax"] = np.broadcast_to(np.asarray(2.0 * d, dtype=np.float32), p.shape[1:]).copy()
            return a
        span = a["c"] - p
        length = np.sqrt(dot(span, span))
        flat = np.flatnonzero(length <= 1e-7 * max(1.0, float(np.max(d))))
        length[flat] = 1.0
        outward = span / length
        a["direction"], a["origin"] = -outward, a["c"]
        # Past p by as much as the cage is in front of it (the ray distance where they touch).
        a["tmax"] = 2.0 * length
        if len(flat):  # where the cage touches the low: along the normal, as without a cage
            dd = d[flat] if np.ndim(d) else d
            nf = n[:, flat] if n is not None else normalised(self.normals.at(face[flat], np.asarray(bary)[flat])["n"])
            outward[:, flat] = nf
            a["direction"][:, flat] = -nf
            a["origin"] = a["c"].copy()
            a["origin"][:, flat] = p[:, flat] + dd * nf
            a["tmax"][flat] = 2.0 * dd
        a["n"] = outward  # heights are measured along the ray, the second try goes along it
        return a

    def first_hits(self, scene, a, low_face, bary, keep_backfaces, threads=None):
        """(face, bary (N, 3), t, rays cast) of the rays ``a``; a sample on a coincident low face hits the
        same point of its high face (t: from the ray's origin to p) and casts no ray."""
        if self.coincident is None:
            hits = scene.intersect(a["origin"].T, a["direction"].T, a["tmax"], keep_backfaces=keep_backfaces,
                                   threads=threads)
            return hits.face, hits.bary, hits.t, len(low_face)
        face, hb = self.coincident.hits(low_face, bary)
        span = a["origin"] - a["p"]
        t = np.sqrt(dot(span, span)).astype(np.float32)
        cast = np.flatnonzero(face < 0)
        if len(cast):
            hits = scene.intersect(a["origin"][:, cast].T, a["direction"][:, cast].T, a["tmax"][cast],
                                   keep_backfaces=keep_backfaces, threads=threads)
            face[cast], hb[cast], t[cast] = hits.face, hits.bary, hits.t
        return face, hb.astype(np.float32), t, len(cast)

    def second_try(self, scene, p, n, keep_backfaces, threads=None):
        """Nearest hit from p along +n and -n (channel-major p, n): face, bary (N, 3), height."""
        reach = self.retry_reach
        # Going out, a hit from behind is expected: p lies under high surface that is more than
        # d out (a tall spike), and that surface point and its normal are the right answer.
        up = scene.intersect(p.T, n.T, reach, keep_backfaces=True, threads=threads)
        down = scene.intersect(p.T, -n.T, reach, keep_backfaces=keep_backfaces, threads=threads)
        t_up = np.where(up.hit, up.t, np.inf)
        t_down = np.where(down.hit, down.t, np.inf)
        use_up = t_up <= t_down
        face = np.where(use_up, up.face, down.face)
        bary = np.where(use_up[:, None], up.bary, down.bary)
        height = np.where(use_up, t_up, -t_down)
        return face, bary, height


def heights(p, n, origins, directions, t):
    """Signed distance from p to the hit origin + t dir, along n (channel-major)."""
    return dot(origins - p, n) + t * dot(directions, n)
