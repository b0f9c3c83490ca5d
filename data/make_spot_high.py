"""Regenerate data/spot_high.ply from data/spot_low.obj (run by hand; never at bake or test time).

Spot's low mesh, welded by position, Loop-subdivided twice (trimesh, 93,696 faces) and then
displaced along its smooth normals by a small procedural pattern
0.006 * sin(40x) sin(40y) sin(40z), so the bake has fine detail to capture.
"""

import sys
from pathlib import Path

import numpy as np
import trimesh

here = Path(__file__).resolve().parent
low = trimesh.load(here / "spot_low.obj", process=False)
welded = trimesh.Trimesh(low.vertices, low.faces, process=True)
v, f = trimesh.remesh.subdivide_loop(welded.vertices, welded.faces, iterations=2)
smooth = trimesh.Trimesh(v, f, process=False)
p, n = smooth.vertices, smooth.vertex_normals
d = 0.006 * np.sin(40 * p[:, 0]) * np.sin(40 * p[:, 1]) * np.sin(40 * p[:, 2])
out = Path(sys.argv[1]) if len(sys.argv) > 1 else here / "spot_high.ply"
trimesh.Trimesh(p + d[:, None] * n, f, process=False).export(out)
print(out, len(f), "faces")
