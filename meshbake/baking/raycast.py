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
- ``scene.occluded(origins, directions, tmax)`` -> (N,) bool: the ray meets
  any high face, front or back, within tmax (Embree's occlusion query, which
  stops at the first surface found instead of finding the nearest).
- Rays go in chunks over a thread pool: embreex releases the GIL inside
  ``rtcIntersect1``, so ``threads`` cores run at once.
- Embree works in float32; origins and directions are converted once.
- ``prepare_high(high)`` loads a high (path or mesh) and builds its scene once;
  ``meshbake.bake`` takes the result in place of the high, so several lows,
  sizes or settings bake against one BVH.
"""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from meshbake.core.threads import close, default_threads, in_order, submit_all
from meshbake.io.load import load_mesh
from meshbake.mesh.interp import CornerTable, normalised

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



class HighScene:
    """The Embree scene of a high-poly mesh, with its face normals for back-face tests."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, vertex_normals: np.ndarray | None = None):
        self.vertices = np.ascontiguousarray(vertices, dtype=np.float64)
        self.faces = np.ascontiguousarray(faces, dtype=np.int64)
        self.normal_table = None if vertex_normals is None else CornerTable(self.faces, n=vertex_normals)
        self._embree, self._lock = None, threading.Lock()
        self.bounds = np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])
        diag = float(np.linalg.norm(self.bounds[1] - self.bounds[0]))
        self.diagonal = diag if diag > 0 else 1.0
        # Step past a rejected back face by a few float32 ulps of the scene's size.
        self._step = 1e-6 * self.diagonal

    @property
    def scene(self):
        """The Embree scene, built on first use (a bake whose groups each cast into their own
        scene never builds the whole high's)."""
        with self._lock:
            if self._embree is None:
                from embreex import rtcore_scene
                from embreex.mesh_construction import TriangleMesh

                scene = rtcore_scene.EmbreeScene(robust=True)
                TriangleMesh(scene, self.vertices.astype(np.float32), self.faces.astype(np.int32))
                # The first cast builds the BVH: here, once, not racing on several threads.
                scene.run(self.vertices[:1].astype(np.float32), np.array([[0, 0, 1]], np.float32))
                self._embree = scene
            return self._embree

    @classmethod
    def from_mesh(cls, mesh) -> "HighScene":
        scene = cls(mesh.vertices, mesh.faces, mesh.vertex_normals)
        scene.mesh = mesh
        return scene

    def commit(self) -> "HighScene":
        """Build the BVH now (Embree otherwise builds it on the first cast)."""
        self.scene  # noqa: B018 (the property builds it)
        return self

    def _run(self, origins, directions, tmax):
        out = self.scene.run(origins, directions, dists=tmax, output=True)
        return out["primID"].astype(np.int64), out["u"], out["v"], out["tfar"], out["Ng"]

    def _cast_chunk(self, origins, directions, tmax, keep_backfaces):
        face, u, v, t, ng = self._run(origins, directions, tmax.copy())
        if not keep_backfaces:
            self._skip_backfaces(origins, directions, tmax, face, u, v, t, ng)
        return face, np.stack([1.0 - u - v, u, v]), t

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
        bary = np.empty((3, n), dtype=np.float32)  # corner-major; exposed as (n, 3)
        t = np.empty(n, dtype=np.float32)

        def work(sl):
            face[sl], bary[:, sl], t[sl] = self._cast_chunk(origins[sl], directions[sl], tmax[sl], keep_backfaces)

        _over_chunks(n, work, threads, progress)
        return Hits(face=face, bary=bary.T, t=t)

    def occluded(self, origins, directions, tmax, threads=None) -> np.ndarray:
        """Whether each ray meets any high face (either facing) within (0, tmax]."""
        origins = np.ascontiguousarray(origins, dtype=np.float32)
        directions = np.ascontiguousarray(directions, dtype=np.float32)
        n = len(origins)
        tmax = np.ascontiguousarray(np.broadcast_to(np.asarray(tmax, dtype=np.float32), (n,)))
        out = np.empty(n, dtype=bool)

        def work(sl):
            # embreex returns 0 for an occluded ray and -1 for a free one; dists is overwritten.
            out[sl] = self.scene.run(origins[sl], directions[sl], dists=tmax[sl].copy(), query="OCCLUDED") >= 0

        _over_chunks(n, work, threads)
        return out

    def interpolate_normals(self, face: np.ndarray, bary: np.ndarray) -> np.ndarray:
        """Unit high-poly normals (3, N) at hits on ``face`` (all >= 0) at ``bary`` (N, 3)."""
        if self.normal_table is None:
            raise ValueError("the high mesh has no vertex normals")
        return normalised(self.normal_table.at(face, bary)["n"])


def _over_chunks(n, work, threads=None, progress=None):
    """``work(slice)`` over chunks of n rays, on ``threads`` threads (serial for one)."""
    chunks = [slice(start, min(n, start + _CHUNK)) for start in range(0, n, _CHUNK)]
    threads = threads or default_threads()
    serial = threads == 1 or n <= _CHUNK
    pool = None if serial else ThreadPoolExecutor(threads)
    try:
        done = map(work, chunks) if serial else in_order(submit_all(pool, work, chunks))
        for sl, _ in zip(chunks, done):
            if progress is not None:
                progress(sl.stop - sl.start)
    finally:
        if pool is not None:
            close(pool)


def prepare_high(high) -> HighScene:
    """Load ``high`` (path or trimesh mesh) and build its Embree scene and BVH once."""
    return HighScene.from_mesh(load_mesh(high, "high")).commit()
