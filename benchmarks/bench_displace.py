"""Produce a 1M-triangle displaced mesh and write it as PLY and as GLB; triangles per second.

    python benchmarks/bench_displace.py

The low is a 5,120-triangle unwrapped sphere, displaced by a 1024^2 16-bit height map with
4 midpoint levels (1,310,720 triangles). Times: displace (subdivide + sample + normals) and
each format's write, separately and in total.
"""

import json
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

import meshbake
from meshbake.io.export import write_mesh
from meshbake.io.png import write_png


def main():
    ico = trimesh.creation.icosphere(subdivisions=4)
    sphere = trimesh.Trimesh(ico.vertices, ico.faces, process=False)
    low = meshbake.unwrap(meshbake.load_mesh(sphere), size=(1024, 1024))
    n = 1024
    y, x = np.mgrid[0:n, 0:n] / n
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        write_png(tmp / "h.png", 0.5 + 0.4 * np.sin(40 * x) * np.cos(30 * y), bit_depth=16)
        levels = 4
        t0 = time.perf_counter()
        mesh = meshbake.displace(low, tmp / "h.png", scale=0.05, subdivisions=levels)
        t1 = time.perf_counter()
        out = {"triangles": len(mesh.faces), "displace_s": round(t1 - t0, 3)}
        for ext in ("ply", "glb"):
            t2 = time.perf_counter()
            write_mesh(tmp / f"out.{ext}", mesh)
            w = time.perf_counter() - t2
            total = (t1 - t0) + w
            out[f"write_{ext}_s"] = round(w, 3)
            out[f"total_{ext}_s"] = round(total, 3)
            out[f"triangles_per_s_{ext}"] = round(len(mesh.faces) / total)
        print(json.dumps(out))


if __name__ == "__main__":
    main()
