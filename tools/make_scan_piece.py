"""Make tests/data/koala_piece.obj: a small decimated, unwrapped piece of a real scan for tests/test_denoise.py.

    python tools/make_scan_piece.py [--scan /work/shared/assets/koala/koala.obj] [--out tests/data/koala_piece.obj]

The koala (99,994 triangles; CC BY 3.0, credit "YahooJAPAN (Thingiverse thing:182225), via
odedstein-meshes") is decimated to 12,000 triangles with meshbake's own ``meshbake.decimate``; the
faces whose centroid has z < -2 (one end of the animal, 3,829 triangles) are kept, their largest
connected part is unwrapped with ``meshbake.unwrap`` (xatlas in its child process) for a 128^2 map
with 2 texels of padding, and written as an OBJ with UVs (v, vt, f), the credit in its first lines.
Run once: the test reads the file and never runs xatlas.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
CREDIT = ("# A piece of the koala scan: CC BY 3.0, credit \"YahooJAPAN (Thingiverse thing:182225), via odedstein-meshes\".\n"
          "# Decimated to 12,000 triangles, the part with z < -2 kept, unwrapped: made by tools/make_scan_piece.py.\n")


def piece(scan_path):
    import trimesh

    import meshbake

    low = meshbake.decimate(meshbake.load_mesh(scan_path), faces=12000)
    part = low.submesh([np.flatnonzero(low.triangles_center[:, 2] < -2.0)], append=True)
    part = max(part.split(only_watertight=False), key=lambda p: len(p.faces))
    return meshbake.unwrap(trimesh.Trimesh(part.vertices, part.faces, process=False), size=(128, 128), padding=2)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scan", default="/work/shared/assets/koala/koala.obj")
    ap.add_argument("--out", default=str(ROOT / "tests/data/koala_piece.obj"))
    args = ap.parse_args()
    mesh = piece(args.scan)
    uv = np.asarray(mesh.visual.uv)
    lines = [CREDIT]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in mesh.vertices]
    lines += [f"vt {u:.6f} {v:.6f}\n" for u, v in uv]
    lines += [f"f {a}/{a} {b}/{b} {c}/{c}\n" for a, b, c in mesh.faces + 1]
    Path(args.out).write_text("".join(lines))
    print(f"{args.out}: {len(mesh.faces)} triangles, {len(mesh.vertices)} vertices, "
          f"{mesh.metadata['unwrap_info']['charts']} charts")


if __name__ == "__main__":
    main()
