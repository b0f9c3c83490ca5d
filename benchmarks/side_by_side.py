"""Helpers for running Blender (a Python with ``bpy``, not a project dependency) beside meshbake.

No ``bpy`` here: Blender runs in a subprocess on ``blender_bake.py`` with a JSON job; this module writes the
meshes it reads (OBJ, exactly the geometry and UVs meshbake bakes) and reads back what it writes.
"""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path

import numpy as np

SCRIPT = Path(__file__).resolve().parent / "blender_bake.py"


def write_obj(path, vertices, faces, uv=None, normals=None, weld=False):
    """An OBJ of triangles. ``uv`` and ``normals`` are per vertex (N, 2) / (N, 3); with ``weld`` vertices at the
    same position share one ``v`` (so Blender sees one connected mesh) while each corner keeps its own ``vt``
    and ``vn``: hard edges as custom split normals, the way a Blender low is modelled."""
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if weld:
        unique, pos = np.unique(np.round(vertices, 9), axis=0, return_inverse=True)
        pos = pos.ravel()
    else:
        unique, pos = vertices, np.arange(len(vertices))
    lines = ["# meshbake benchmark case"]
    lines += [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in unique]
    if uv is not None:
        lines += [f"vt {u:.9g} {v:.9g}" for u, v in np.asarray(uv, dtype=np.float64)]
    if normals is not None:
        lines += [f"vn {x:.9g} {y:.9g} {z:.9g}" for x, y, z in np.asarray(normals, dtype=np.float64)]
    for f in faces:
        corners = []
        for i in f:
            p = pos[i] + 1
            if uv is not None and normals is not None:
                corners.append(f"{p}/{i + 1}/{i + 1}")
            elif uv is not None:
                corners.append(f"{p}/{i + 1}")
            elif normals is not None:
                corners.append(f"{p}//{i + 1}")
            else:
                corners.append(f"{p}")
        lines.append("f " + " ".join(corners))
    Path(path).write_text("\n".join(lines) + "\n")
    return Path(path)


def run_blender(python: str, job: dict, workdir) -> dict:
    """Run ``blender_bake.py`` on ``job`` (written to ``workdir/job.json``) with ``python``; the JSON it prints,
    plus ``whole_process_s``: the wall time of the whole Blender process, start-up and import included."""
    path = Path(workdir) / f"job_{job.get('name', 'bake')}.json"
    path.write_text(json.dumps(job))
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)  # Blender's own Python: nothing of meshbake's
    t0 = time.perf_counter()
    out = subprocess.run([python, str(SCRIPT), "--job", str(path)], capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    if out.returncode:
        raise SystemExit(f"Blender failed ({python}):\n{out.stderr[-3000:]}{out.stdout[-2000:]}")
    line = next(x for x in reversed(out.stdout.strip().splitlines()) if x.startswith("{"))
    result = json.loads(line)
    result["whole_process_s"] = round(wall, 2)
    return result


def load_average() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())
