"""MikkTSpace tangents for a 1M-corner mesh against a numpy floor measured in the same run.

    python benchmarks/bench_tangents.py [--grid 410]

The mesh is a wavy grid (410 x 410 vertices: 334,562 triangles, 1,003,686 corners) with smooth
normals and UVs. Timed, best of 5 (wall and CPU seconds):
- ``corner_tangents``: meshbake.mesh.mikktspace on the per-corner arrays (the algorithm);
- ``split_tangent_space``: the bake's whole tangent stage (corners gathered from the mesh,
  MikkTSpace, the vertex split);
- ``lengyel``: the old per-vertex method, for comparison;
- the floor: one numpy pass computing every triangle's dP/du from its corners' positions and UVs
  (the least work any per-face tangent method does), and the ratios against it.
"""

import argparse
import json

import numpy as np
import trimesh
from timing import best

from meshbake.mesh.mikktspace import corner_tangents
from meshbake.mesh.tangent_space import split_tangent_space, tangents


def wavy_grid(n):
    t = np.linspace(0.0, 1.0, n)
    x, y = (a.ravel() for a in np.meshgrid(t, t))
    z = 0.05 * np.sin(6 * x) * np.cos(5 * y)
    normals = np.column_stack([-0.3 * np.cos(6 * x) * np.cos(5 * y), 0.25 * np.sin(6 * x) * np.sin(5 * y),
                               np.ones_like(x)])
    i = np.arange(n * n).reshape(n, n)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, 1:].ravel(), i[1:, :-1].ravel()
    faces = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    mesh = trimesh.Trimesh(np.column_stack([x, y, z]), faces, process=False,
                           vertex_normals=normals / np.linalg.norm(normals, axis=1, keepdims=True),
                           visual=trimesh.visual.TextureVisuals(uv=np.column_stack([x, y]) * 0.9 + 0.05))
    return mesh


def face_dpdu(p, t):
    """The floor: dP/du of every triangle from its three corners (one vectorised pass)."""
    e1, e2 = p[1::3] - p[0::3], p[2::3] - p[0::3]
    d1, d2 = t[1::3] - t[0::3], t[2::3] - t[0::3]
    return d2[:, 1:2] * e1 - d1[:, 1:2] * e2


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", type=int, default=410)
    mesh = wavy_grid(ap.parse_args().grid)
    c = mesh.faces.reshape(-1)
    p, n, t = mesh.vertices[c], mesh.vertex_normals[c], mesh.visual.uv[c]
    floor = best(lambda: face_dpdu(p, t))
    algo = best(lambda: corner_tangents(p, n, t))
    stage = best(lambda: split_tangent_space(mesh))
    lengyel = best(lambda: tangents(mesh, "lengyel"))
    print(json.dumps({
        "corners": len(c), "triangles": len(mesh.faces),
        "corner_tangents_s": round(algo[0], 3), "corner_tangents_cpu_s": round(algo[1], 3),
        "split_tangent_space_s": round(stage[0], 3), "split_tangent_space_cpu_s": round(stage[1], 3),
        "lengyel_s": round(lengyel[0], 3),
        "floor_face_dpdu_s": round(floor[0], 4),
        "ratio_corner_tangents_vs_floor": round(algo[0] / floor[0], 1),
        "ratio_split_tangent_space_vs_floor": round(stage[0] / floor[0], 1),
        "under_1s": algo[0] < 1.0}))


if __name__ == "__main__":
    main()
