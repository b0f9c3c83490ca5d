"""The per-sample record a band hands to every map's ``sample``.

Contract
- One :class:`Samples` per band holds the samples whose ray hit the high
  (N of them), channel-major like :mod:`meshbake.mesh.interp`:
  ``texel`` (N,) flat texel index, ``stratum`` (N,) the sample's index within
  its texel (0 .. k-1 for ``--samples k``), ``face`` / ``bary`` (N,), (N, 3):
  the hit on the high; ``height`` (N,) (when a map needs "height").
- Computed on first use and shared by the maps of the band:
  ``high_normal`` (3, N) the high's interpolated unit normal at the hit,
  ``position`` (3, N) the hit point, ``geometric_normal`` (3, N) the high
  face's unit normal turned to the side of ``high_normal``, and
  ``to_tangent(v)``: (3, N) vectors into the low's tangent frame at each
  sample (the frame the normal map uses; needs "frame").
- ``occluders``: what the maps' own rays (ao, thickness) meet: the whole
  high (``scene``) or, with ``--ao-occluders group``, the sample's bake group.
- ``shared`` is a dict for results two maps compute the same way (the AO
  rays of ao and bent-normal); ``counts`` collects the rays maps cast;
  ``prepared[name]`` is what map ``name``'s ``prepare`` made for the bake;
  ``interpolate(per_vertex)`` (C, N): values of the high's vertices (V, C)
  at the hits, by the hits' barycentrics (``interpolate_at(per_vertex, on)``:
  at the hits ``on`` only).
- ``shading_normal`` (3, N): the normal the normal maps read: ``high_normal``
  perturbed by the high's normal texture where it has one and the bake uses it
  (:mod:`meshbake.maps.shading`, ``prepared["shading"]``), else ``high_normal``.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from meshbake.mesh.encode import to_tangent_space
from meshbake.mesh.interp import cross, dot, normalised, rows


class Samples:
    def __init__(self, scene, settings, texel, stratum, face, bary, height=None, frame=None, occluders=None,
                 prepared=None):
        self.scene, self.settings = scene, settings
        self.occluders = scene if occluders is None else occluders
        self.texel, self.stratum, self.face, self.bary = texel, stratum, face, bary
        self.height = height
        self._frame = frame  # (N, T, w) of the low at each sample
        self.shared, self.counts = {}, {}
        self.prepared = prepared or {}

    def __len__(self) -> int:
        return len(self.face)

    @cached_property
    def high_normal(self) -> np.ndarray:
        return self.scene.interpolate_normals(self.face, self.bary)

    @cached_property
    def _corners(self):
        v = self.scene.vertices
        f = rows(self.scene.faces, self.face)
        return rows(v, f[:, 0]).T, rows(v, f[:, 1]).T, rows(v, f[:, 2]).T

    @cached_property
    def position(self) -> np.ndarray:
        a, b, c = self._corners
        w = np.asarray(self.bary, dtype=np.float64).T
        return a * w[0] + b * w[1] + c * w[2]

    @cached_property
    def geometric_normal(self) -> np.ndarray:
        a, b, c = self._corners
        ng = normalised(cross(b - a, c - a))
        return ng * np.where(dot(ng, self.high_normal) < 0, -1.0, 1.0)

    @cached_property
    def shading_normal(self) -> np.ndarray:
        stage = self.prepared.get("shading")
        return self.high_normal if stage is None else stage.normals(self)

    def interpolate_at(self, per_vertex: np.ndarray, on: np.ndarray) -> np.ndarray:
        f = rows(self.scene.faces, self.face[on])
        w = np.asarray(self.bary, dtype=np.float64)[on]
        return _weighted(per_vertex, f, w)

    def interpolate(self, per_vertex: np.ndarray) -> np.ndarray:
        f = rows(self.scene.faces, self.face)
        return _weighted(per_vertex, f, np.asarray(self.bary, dtype=np.float64))

    def to_tangent(self, v: np.ndarray) -> np.ndarray:
        normal, tangent, w = self._frame
        return to_tangent_space(v, normal, tangent, w)

    def count(self, name: str, n: int) -> None:
        self.counts[name] = self.counts.get(name, 0) + int(n)


def _weighted(per_vertex, f, w):
    """(C, N): per-vertex values at the corners ``f`` (N, 3) weighted by ``w`` (N, 3)."""
    return (rows(per_vertex, f[:, 0]) * w[:, :1] + rows(per_vertex, f[:, 1]) * w[:, 1:2]
            + rows(per_vertex, f[:, 2]) * w[:, 2:]).T
