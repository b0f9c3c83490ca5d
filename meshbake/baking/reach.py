"""How far above (and below) the low the high reaches, per low vertex: ray distances that see every detail,
and the automatic cage.

Contract
- ``vertex_reach(high, low, threads)`` -> (V,) object units: every high vertex
  (evenly strided down to ``MAX_POINTS``) casts along + and - its normal into
  the low; the nearest low hit within a quarter of the low's bounding-box
  diagonal, at under 60 degrees to that low face's normal, places the high
  point at offset t * |cos| from the low (outside or inside) over that face. A
  low vertex's reach is the largest offset over the faces within two rings of
  its position (matched by position, across UV seams and hard edges), so a
  floating detail (a cap's top) raises the rays of the faces under it and of
  their neighbours.
- ``vertex_distances(base, reach)`` -> (V,) ray distance per low vertex, or
  None when ``base`` (the auto distance from the low's probes) already covers
  every reach: max(base, ``MARGIN`` * reach). The bake interpolates it over
  each face, so a ray starts above the farthest part of the high over its
  neighbourhood (``RULE`` is the report's wording).
- ``auto_cage(low, normals, reach, base)``: the low's vertices pushed along the
  averaged normals so that every face around a vertex moves out by
  max(``MARGIN`` * reach, base / 4) + 0.1 % of the low's diagonal (divided by
  the smallest cosine between the averaged normal and those faces' normals,
  at least 0.25; the rays of a cage reach as far inside as the cage is outside,
  so reach counts both sides): a trimesh of the low's faces.
- ``group_reach(high, low, low_group, high_faces, threads)``: ``vertex_reach``
  of each bake group on its own (its high faces over its low faces), the
  largest where groups share a vertex; ``vertex_base(low, face_distance)``:
  the largest per-face ray distance around each vertex (the groups' own auto
  distances), the ``base`` ``auto_cage`` then takes per vertex.
- ``cage_for_file(cage, original, vertex_map)``: that cage on the vertices of
  the low as loaded (before the UV-unwrap and tangent split), with its UVs, so
  the written ``{stem}_cage.obj`` has the low's topology and can be given back
  with ``--cage``.
"""

from __future__ import annotations

import numpy as np

from meshbake.mesh.normals import bounding_diagonal, position_groups

MAX_POINTS = 400_000
MARGIN = 1.25
MIN_COS = 0.5
RULE = ("max(1.5 x p99 of the low's probe distances, 1.25 x the farthest high point above or below the low "
        "around each vertex), interpolated per face")


def vertex_reach(high, low, threads=None) -> np.ndarray:
    from .raycast import HighScene

    faces = np.asarray(low.faces)
    points = np.asarray(high.vertices, dtype=np.float64)
    normals = np.asarray(high.vertex_normals, dtype=np.float64)
    step = max(1, -(-len(points) // MAX_POINTS))
    points, normals = points[::step], normals[::step]
    scene = HighScene(low.vertices, faces)
    reach = 0.25 * bounding_diagonal(low.vertices)
    best_t, best_f = np.full(len(points), np.inf), np.full(len(points), -1)
    for sign in (-1.0, 1.0):
        hits = scene.intersect(points, sign * normals, reach, keep_backfaces=True, threads=threads)
        closer = hits.hit & (hits.t < best_t)
        best_t, best_f = np.where(closer, hits.t, best_t), np.where(closer, hits.face, best_f)
    found = best_f >= 0
    face_n = np.asarray(low.face_normals, dtype=np.float64)
    cos = np.abs(np.sum(normals[found] * face_n[best_f[found]], axis=1))
    keep = cos >= MIN_COS
    offset = best_t[found][keep] * cos[keep]
    per_face = np.zeros(len(faces))
    np.maximum.at(per_face, best_f[found][keep], offset)
    group = position_groups(low.vertices)
    per_group = np.zeros(group.max() + 1 if len(group) else 0)
    np.maximum.at(per_group, group[faces].ravel(), np.repeat(per_face, 3))
    ring = np.zeros(len(per_group))
    np.maximum.at(ring, group[faces].ravel(), np.repeat(per_group[group[faces]].max(axis=1), 3))
    return ring[group]


def vertex_distances(base: float, reach: np.ndarray):
    d = np.maximum(base, MARGIN * reach)
    return None if not np.any(d > base) else d


def group_reach(high, low, low_group, high_faces, threads=None) -> np.ndarray:
    import trimesh

    far = np.zeros(len(low.vertices))
    faces = np.asarray(low.faces)
    for g, part in enumerate(high_faces):
        mine = np.flatnonzero(np.asarray(low_group) == g)
        if not len(mine):
            continue
        part_high = high if part is None else high.submesh([np.asarray(part)], append=True)
        part_low = trimesh.Trimesh(vertices=low.vertices, faces=faces[mine], process=False)
        far = np.maximum(far, vertex_reach(part_high, part_low, threads))
    return far


def vertex_base(low, face_distance) -> np.ndarray:
    base = np.zeros(len(low.vertices))
    np.maximum.at(base, np.asarray(low.faces).ravel(), np.repeat(np.asarray(face_distance, np.float64), 3))
    return base


def auto_cage(low, normals, reach, base):
    import trimesh

    push = np.maximum(MARGIN * reach, base / 4) + 1e-3 * bounding_diagonal(low.vertices)
    # Along the averaged normal, far enough that every face around the vertex moves out by ``push``.
    faces = np.asarray(low.faces)
    group = position_groups(low.vertices)
    cos = np.ones(group.max() + 1)
    face_cos = np.sum(np.asarray(low.face_normals)[:, None, :] * np.asarray(normals)[faces], axis=2)
    np.minimum.at(cos, group[faces].ravel(), face_cos.ravel())
    push = push / np.clip(cos[group], 0.25, 1.0)
    vertices = np.asarray(low.vertices, dtype=np.float64) + push[:, None] * np.asarray(normals)
    return trimesh.Trimesh(vertices=vertices, faces=low.faces, process=False)


def cage_for_file(cage, original, vertex_map, unwrap_vmapping=None):
    """The cage on ``original``'s vertices (the low as loaded), keeping its UVs and faces."""
    loaded = np.asarray(vertex_map)
    if unwrap_vmapping is not None:
        loaded = np.asarray(unwrap_vmapping)[loaded]
    vertices = np.array(original.vertices, dtype=np.float64)
    vertices[loaded] = np.asarray(cage.vertices)
    out = original.copy()
    out.vertices = vertices
    return out
