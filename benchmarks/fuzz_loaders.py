"""Coverage-guided fuzzing of the mesh loaders and the PNG reader with atheris (not part of CI).

    pip install atheris
    python benchmarks/fuzz_loaders.py --target mesh --seconds 300
    python benchmarks/fuzz_loaders.py --target png --seconds 300
    python benchmarks/fuzz_loaders.py --all --seconds 600     # every target, the time split between them

A finding is any exception other than meshbake's own ``MeshbakeError`` (the one-line errors the CLI
prints), a crash, or an input that takes longer than ``--timeout`` seconds. atheris writes the input
that triggered it as ``crash-*`` / ``timeout-*`` in the current folder; rerun it with
``python benchmarks/fuzz_loaders.py --target T FILE``. Seeds are small valid files made here.
Each target prints its executions per second and the number of findings when it ends.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

TARGETS = ("mesh", "png", "gltf")
# The first input byte picks the format, so one corpus covers every loader.
MESH_EXTS = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")


def _seed_meshes() -> list[bytes]:
    import trimesh

    from meshbake.io.gltf import encode_glb

    m = trimesh.creation.box()
    uv = np.c_[m.vertices[:, 0], m.vertices[:, 1]] * 0.5 + 0.5
    seeds = []
    for k, ext in enumerate(MESH_EXTS[:4]):
        data = m.export(file_type=ext[1:])
        seeds.append(bytes([k]) + (data.encode() if isinstance(data, str) else data))
    tangents = np.tile([1.0, 0, 0, 1], (len(m.vertices), 1))
    glb = encode_glb(m.vertices, m.vertex_normals, uv, tangents, m.faces)
    seeds.append(bytes([4]) + glb)
    seeds.append(bytes([0]) + b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nvn 0 0 1\nf 1/1/1 2/2/1 3/3/1\n")
    return seeds


def _seed_pngs() -> list[bytes]:
    from meshbake.io.png import encode_png

    rng = np.random.default_rng(0)
    return [encode_png(rng.random((5, 7)), 16), encode_png(rng.random((4, 4, 3)), 8),
            encode_png(rng.random((3, 6, 4)), 16, text={"meshbake:height_min": "0", "meshbake:height_max": "1"})]


def _try(reader, path: str, data: bytes) -> None:
    """Write ``data`` to ``path`` and read it; meshbake's own errors are the expected outcome."""
    from meshbake.core.errors import MeshbakeError

    with open(path, "wb") as f:
        f.write(data)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            reader(path)
    except MeshbakeError:
        pass


def _mesh_input(data: bytes, folder: str):
    from meshbake.io.load import load_mesh

    if data:
        _try(load_mesh, os.path.join(folder, "fuzz" + MESH_EXTS[data[0] % len(MESH_EXTS)]), data[1:])


def _png_input(data: bytes, folder: str):
    from meshbake.height.heightmap import read_height_map

    _try(read_height_map, os.path.join(folder, "fuzz.png"), data)


def _gltf_input(data: bytes, folder: str):
    from meshbake.io.gltf_read import read_gltf

    _try(read_gltf, os.path.join(folder, "fuzz.glb"), data)


def run_target(target: str, seconds: int, timeout: int, files: list[str]) -> int:
    import atheris

    with atheris.instrument_imports(include=["meshbake"]):
        import importlib
        import pkgutil

        import meshbake

        for mod in pkgutil.walk_packages(meshbake.__path__, "meshbake."):  # lazy imports too
            if not mod.name.startswith(("meshbake.preview", "meshbake.batch")):
                importlib.import_module(mod.name)
    folder = tempfile.mkdtemp(prefix=f"meshbake-fuzz-{target}-")
    corpus = os.path.join(folder, "corpus")
    os.makedirs(corpus)
    seeds = _seed_pngs() if target == "png" else _seed_meshes()
    if target == "gltf":
        seeds = [s[1:] for s in seeds if s[0] == 4]
    for i, s in enumerate(seeds):
        Path(corpus, f"seed{i}").write_bytes(s)
    one = {"mesh": _mesh_input, "png": _png_input, "gltf": _gltf_input}[target]
    argv = [sys.argv[0], f"-timeout={timeout}", "-rss_limit_mb=4096", "-print_final_stats=1"]
    argv += files if files else [f"-max_total_time={seconds}", corpus]
    atheris.Setup(argv, lambda data: one(data, folder))
    atheris.Fuzz()
    return 0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--target", choices=TARGETS, default="mesh")
    p.add_argument("--all", action="store_true", help="run every target in turn, splitting --seconds")
    p.add_argument("--seconds", type=int, default=60)
    p.add_argument("--timeout", type=int, default=10, help="seconds one input may take before it is a hang")
    p.add_argument("files", nargs="*", help="inputs to replay instead of fuzzing")
    args = p.parse_args()
    if args.all:
        share = max(1, args.seconds // len(TARGETS))
        codes = [subprocess.call([sys.executable, __file__, "--target", t, "--seconds", str(share),
                                  "--timeout", str(args.timeout)]) for t in TARGETS]
        print(f"fuzz: {len(TARGETS)} targets, {share} s each, exit codes {codes}")
        return max(codes)
    return run_target(args.target, args.seconds, args.timeout, args.files)


if __name__ == "__main__":
    sys.exit(main())
