"""The production-size benchmark meshes of bench_scale.py, generated once into a cache folder.

A bumpy sphere (an icosphere of 5.2M or 21M triangles, radius 1 +- 1 %) as an OBJ with
``v``/``vn`` lines and ``f v//vn`` faces, and as a binary PLY with float32 positions and
normals; the low is a 5,120-face icosphere without UVs. The folder defaults to
``~/.cache/meshbake-bench`` (``MESHBAKE_BENCH_CACHE`` overrides it), outside the repository.

    python benchmarks/scale_case.py 9        # writes bumpy_s9.obj / .ply (5.2M triangles)
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

SUBDIVISIONS = {"5M": 9, "20M": 10}


def cache_dir() -> Path:
    folder = Path(os.environ.get("MESHBAKE_BENCH_CACHE", Path.home() / ".cache" / "meshbake-bench"))
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def bumpy_sphere(subdivisions: int):
    """(vertices, faces, normals) of the bumpy icosphere with area-weighted vertex normals."""
    import trimesh

    ico = trimesh.creation.icosphere(subdivisions=subdivisions)
    v = np.asarray(ico.vertices)
    bump = 1.0 + 0.01 * np.sin(40 * v[:, 0]) * np.sin(40 * v[:, 1]) * np.sin(40 * v[:, 2])
    v = v * bump[:, None]
    faces = np.asarray(ico.faces, dtype=np.int64)
    from meshbake.mesh.normals import smooth_normals

    return v, faces, smooth_normals(v, faces)


def _write_lines(fh, prefix: str, rows: np.ndarray, fmt: str, block: int = 1 << 18):
    """Write ``prefix`` + formatted rows, a block of rows at a time (one % per block)."""
    line = prefix + " ".join([fmt] * (rows.shape[1] // fmt.count("%"))) + "\n"
    for s in range(0, len(rows), block):
        part = rows[s:s + block]
        fh.write((line * len(part)) % tuple(part.ravel()))


def write_obj(path: Path, v, faces, normals):
    tmp = path.with_suffix(".tmp")
    with open(tmp, "w") as fh:
        fh.write("# bumpy sphere for meshbake benchmarks\no bumpy\n")
        _write_lines(fh, "v ", v, "%.6f")
        _write_lines(fh, "vn ", normals, "%.6f")
        f1 = faces + 1
        _write_lines(fh, "f ", np.repeat(f1, 2, axis=1), "%d//%d")
    tmp.replace(path)


def write_ply(path: Path, v, faces, normals):
    vert = np.empty(len(v), dtype=[(k, "<f4") for k in ("x", "y", "z", "nx", "ny", "nz")])
    for i, k in enumerate("xyz"):
        vert[k], vert["n" + k] = v[:, i], normals[:, i]
    face = np.empty(len(faces), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    face["n"], face["i"] = 3, faces
    header = ("ply\nformat binary_little_endian 1.0\n"
              f"element vertex {len(v)}\n" + "".join(f"property float {k}\n" for k in vert.dtype.names)
              + f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n")
    tmp = path.with_suffix(".tmp")
    with open(tmp, "wb") as fh:
        fh.write(header.encode("ascii"))
        fh.write(vert.tobytes())
        fh.write(face.tobytes())
    tmp.replace(path)


def case_files(subdivisions: int) -> tuple:
    """(obj path, ply path) of the cached high, generated when missing."""
    folder = cache_dir()
    obj, ply = folder / f"bumpy_s{subdivisions}.obj", folder / f"bumpy_s{subdivisions}.ply"
    if not (obj.exists() and ply.exists()):
        v, faces, normals = bumpy_sphere(subdivisions)
        if not ply.exists():
            write_ply(ply, v, faces, normals)
        if not obj.exists():
            write_obj(obj, v, faces, normals)
    return obj, ply


def low_file() -> Path:
    import trimesh

    path = cache_dir() / "ico_5120_low.obj"
    if not path.exists():
        ico = trimesh.creation.icosphere(subdivisions=4)
        with open(path, "w") as fh:
            _write_lines(fh, "v ", np.asarray(ico.vertices), "%.9f")
            _write_lines(fh, "f ", np.asarray(ico.faces) + 1, "%d")
    return path


if __name__ == "__main__":
    for s in sys.argv[1:] or ["9"]:
        print(case_files(int(s)))
    print(low_file())
