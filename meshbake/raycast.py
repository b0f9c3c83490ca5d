"""Cast bake rays at a high-poly mesh with Embree (embreex).

Contract
- :class:`HighScene` is the prepared object: the Embree scene of one high
  mesh (robust mode, which closes the cracks between triangles that make
  rays slip through shared edges), built once and reused for every cast.
- ``scene.intersect(origins, directions, tmax)`` -> :class:`Hits` per ray:
  ``face`` (-1 for a miss), ``bary`` (b0, b1, b2 on that high face, with
  Embree's u, v as b1, b2), ``t`` (distance along the unit direction).
- Back faces (the ray travels along the high face's outward normal) are
  skipped by default: the ray continues past them. ``keep_backfaces=True``
  accepts them.
- Rays go in chunks over a thread pool: embreex releases the GIL inside
  ``rtcIntersect1``, so ``threads`` cores run at once.
- Embree works in float32; origins and directions are converted once.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

_CHUNK = 1 << 15
_MAX_BACKFACE_SKIPS = 8


@dataclass
class Hits:
    face: np.ndarray  # (N,) int64, -1 for a miss
    bary: np.ndarray  # (N, 3) float32
    t: np.ndarray  # (N,) float32 distance along the unit ray direction

    @property
    def hit(self) -> np.ndarray:
        return self.face >= 0


def default_threads() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


class HighScene:
    """The Embree scene of a high-poly mesh, with its face normals for back-face tests."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, vertex_normals: np.ndarray | None = None):
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        self.vertices = np.ascontiguousarray(vertices, dtype=np.float64)
        self.faces = np.ascontiguousarray(faces, dtype=np.int64)
        # Per-face corner normals in float32: one gather per hit when encoding.
        self.corner_normals = None if vertex_normals is None else \
            np.asarray(vertex_normals, dtype=np.float32)[self.faces]
        self.scene = rtcore_scene.EmbreeScene(robust=True)
        TriangleMesh(self.scene, self.vertices.astype(np.float32), self.faces.astype(np.int32))
        diag = float(np.linalg.norm(np.ptp(self.vertices, axis=0)))
        self.diagonal = diag if diag > 0 else 1.0
        # Step past a rejected back face by a few float32 ulps of the scene's size.
        self._step = 1e-6 * self.diagonal

    @classmethod
    def from_mesh(cls, mesh) -> "HighScene":
        return cls(mesh.vertices, mesh.faces, mesh.vertex_normals)

    def _run(self, origins, directions, tmax):
        out = self.scene.run(origins, directions, dists=tmax, output=True)
        return out["primID"].astype(np.int64), out["u"], out["v"], out["tfar"], out["Ng"]

    def _cast_chunk(self, origins, directions, tmax, keep_backfaces):
        face, u, v, t, ng = self._run(origins, directions, tmax.copy())
        if not keep_backfaces:
            self._skip_backfaces(origins, directions, tmax, face, u, v, t, ng)
        bary = np.empty((len(face), 3), dtype=np.float32)
        bary[:, 1], bary[:, 2] = u, v
        bary[:, 0] = 1.0 - u - v
        return face, bary, t

    def _skip_backfaces(self, origins, directions, tmax, face, u, v, t, ng):
        travelled = np.zeros(len(face), dtype=np.float32)
        for _ in range(_MAX_BACKFACE_SKIPS):
            back = np.flatnonzero((face >= 0) & (np.einsum("ij,ij->i", ng, directions) > 0))
            if len(back) == 0:
                return
            skip = travelled[back] + t[back] + self._step
            o = np.ascontiguousarray(origins[back] + directions[back] * skip[:, None], dtype=np.float32)
            remaining = (tmax[back] - skip).astype(np.float32)
            live = remaining > 0
            f2, u2, v2, t2, ng2 = self._run(o, np.ascontiguousarray(directions[back]), np.maximum(remaining, 0))
            f2[~live] = -1
            face[back], u[back], v[back], ng[back] = f2, u2, v2, ng2
            t[back] = np.where(f2 >= 0, skip + t2, t[back])
            travelled[back] = skip
        face[(face >= 0) & (np.einsum("ij,ij->i", ng, directions) > 0)] = -1

    def intersect(self, origins, directions, tmax, keep_backfaces=False, threads=None, progress=None) -> Hits:
        """First (front-facing) hit of each ray within [0, tmax]."""
        origins = np.ascontiguousarray(origins, dtype=np.float32)
        directions = np.ascontiguousarray(directions, dtype=np.float32)
        n = len(origins)
        tmax = np.ascontiguousarray(np.broadcast_to(np.asarray(tmax, dtype=np.float32), (n,)))
        face = np.empty(n, dtype=np.int64)
        bary = np.empty((n, 3), dtype=np.float32)
        t = np.empty(n, dtype=np.float32)

        def work(start):
            sl = slice(start, min(n, start + _CHUNK))
            face[sl], bary[sl], t[sl] = self._cast_chunk(origins[sl], directions[sl], tmax[sl], keep_backfaces)
            return sl.stop - sl.start

        starts = range(0, n, _CHUNK)
        threads = threads or default_threads()
        if threads == 1 or n <= _CHUNK:
            done = map(work, starts)
        else:
            pool = ThreadPoolExecutor(max_workers=threads)
            done = pool.map(work, starts)
        try:
            for count in done:
                if progress is not None:
                    progress(count)
        finally:
            if threads != 1 and n > _CHUNK:
                pool.shutdown()
        return Hits(face=face, bary=bary, t=t)

    def interpolate_normals(self, hits: Hits) -> np.ndarray:
        """Unit high-poly normal at each hit, from its vertex normals (misses: zeros)."""
        out = np.zeros((len(hits.face), 3), dtype=np.float32)
        ok = hits.face >= 0
        if self.corner_normals is None or not ok.any():
            return out
        n = np.einsum("ik,ikj->ij", hits.bary[ok], self.corner_normals[hits.face[ok]])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
        out[ok] = n
        return out
