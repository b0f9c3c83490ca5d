"""UV-unwrap a low-poly mesh with xatlas, isolated in a child process.

API
---
``unwrap(mesh, size=(1024, 1024), padding=16, timeout=120.0) -> trimesh.Trimesh``
    Returns a NEW ``trimesh.Trimesh`` (``process=False``):

    * ``vertices`` are xatlas's split vertices: ``new.vertices == mesh.vertices[vmapping]``
      exactly (the float64 input positions, not xatlas's float32 copy);
    * ``faces`` are the new indices, same count, order and winding as ``mesh.faces``
      (``vmapping[new.faces] == mesh.faces``);
    * ``visual = TextureVisuals(uv=uv)`` with ``uv`` in [0, 1], OBJ/glTF-loader
      convention: **v points up**, texel row 0 (top row of the image array) is v = 1.
      xatlas itself returns v pointing *down* (its v = y / height with y the image row,
      checked against xatlas's own chart image), so we store ``v = 1 - v_xatlas``;
    * ``vertex_normals`` are ``mesh.vertex_normals[vmapping]``, bitwise, stored in
      trimesh's cache so they are never recomputed;
    * ``metadata["unwrap_vmapping"]`` (int64, new -> old vertex index) and
      ``metadata["unwrap_info"]`` (charts, xatlas atlas size, xatlas padding, seconds).

    ``size`` is the texture size as (width, height) in texels.

``hint``: the advice a failure ends with (default: supply UVs and use ``--unwrap never``).

``needs_unwrap(mesh, mode) -> bool`` with mode "auto" (unwrap only when the mesh has no
usable UVs), "always" or "never".  ``has_uvs(mesh) -> bool``.

Packing
-------
xatlas packs on a grid of ``R = min(width, height, PACK_MAX_RES)`` texels: its packing time
grows ~R^2 (icosphere(3), padding 12: 0.1 s at 1024, 0.5 s at 2048, 1.7 s at 4096) while
chart coverage did not improve, and only padding / R matters for the layout.
xatlas 0.0.11 with ``texels_per_unit = 0`` does not honour ``resolution`` exactly: it
guesses a texel density for ~75 % utilisation and the atlas comes out e.g. 1380x1157 for
resolution 1024.  Its UVs are normalised by that atlas size, so they fill [0, 1]^2 and the
atlas is stretched (slightly anisotropically, harmless for baking) onto the texture.  We
keep that: forcing an exact 1024^2 atlas with the random packer wastes ~30-45 % of the
texels.  The cost is that xatlas's padding shrinks by ``s = min(width / atlas_w,
height / atlas_h)``.  xatlas dilates every chart (8-neighbour) by ``p`` texels and padded
charts never overlap, so charts are >= ``2 p`` atlas texels apart (Chebyshev), i.e.
>= ``2 p s`` texture texels.  We start with ``p = ceil(padding / (1.4 k))``, ``k =
min(width, height) / R`` (expects s >= 0.7 k, true for most meshes measured) and, while
``2 p s < padding``, raise ``p`` and re-pack the same charts from their UVs (packing
only, no re-charting: ~0.05-0.1 s).  Result: charts are separated by at least
``min(padding, MAX_CHART_GAP, min(width, height) // 32)`` texels of the final texture in both axes.  ChartOptions are xatlas defaults
(``max_iterations`` is already 1, the fastest); ``bruteForce`` is off.  Charts may come out
mirrored (xatlas "rotates" charts by swapping u and v, and its planar/ortho projections pick
either handedness); orientation is consistent inside each chart, so tangent frames need a
per-vertex handedness sign, as MikkTSpace provides.

Isolation
---------
xatlas 0.0.11 can segfault (an 82k-face icosphere takes the interpreter down) and can run
for minutes on curved meshes, so it runs in ``sys.executable -c <worker>``: a fresh
interpreter that imports only numpy and xatlas (~0.1 s start, against ~0.7 s for a
multiprocessing "spawn" child that re-imports trimesh; "fork" is unsafe with threads).
Arrays travel as raw bytes over stdin/stdout.  A signal death becomes a one-line
``MeshbakeError``; so does exceeding ``timeout`` (the child is killed and reaped).
``WORKER`` is the child's source (tests replace it to reach the crash path).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import numpy as np

from meshbake.core.errors import InputError, MeshbakeError, UsageError

from .modes import UNWRAP_MODES

PACK_MAX_RES = 1024  # see "Packing" above
# xatlas's packing time grows steeply with its padding (minutes at 256): charts are separated by
# at most this many texels; a larger --padding still dilates that far into the empty texels.
MAX_CHART_GAP = 32

# Runs in the child.  Reads a JSON header line + raw arrays on stdin, writes a JSON header
# line + raw arrays on stdout.  Kept import-light on purpose: start-up time is the floor of
# every unwrap.
WORKER = r"""
import json, math, os, sys
try:
    import resource  # a crashing xatlas must not leave a core file of a big process
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
except Exception:
    pass
out = os.fdopen(os.dup(1), "wb")
os.dup2(2, 1)  # anything printed by C code goes to stderr, not into our binary reply
inp = sys.stdin.buffer
job = json.loads(inp.readline())
import numpy as np
nv, nf = job["nv"], job["nf"]
verts = np.frombuffer(inp.read(12 * nv), np.float32).reshape(nv, 3)
faces = np.frombuffer(inp.read(12 * nf), np.uint32).reshape(nf, 3)
import xatlas

def generate(add, pad, tpu, res):
    atlas = xatlas.Atlas()
    add(atlas)
    po = xatlas.PackOptions()
    po.resolution, po.padding, po.texels_per_unit, po.bruteForce = res, pad, tpu, False
    atlas.generate(xatlas.ChartOptions(), po)
    vmap, idx, uv = atlas[0]
    return vmap, idx, uv, atlas.width, atlas.height, atlas.chart_count, atlas.atlas_count

W, H = job["size"]
need, res = job["padding"], job["pack_res"]
MAX_PAD = 32  # = MAX_CHART_GAP: xatlas's packing time grows steeply with its padding
pad = math.ceil(need * res / min(W, H) / 1.4)  # expects s >= 0.7: usually no re-pack needed
vmap, idx, uv, aw, ah, charts, atlases = generate(
    lambda a: a.add_mesh(verts, faces), pad, 0.0, res)
for _ in range(10):
    s = min(W / aw, H / ah)
    if 2 * pad * s >= need:
        break
    pad = max(pad + 1, math.ceil(need / (2 * s)))
    if pad > 4 * MAX_PAD:
        raise SystemExit(f"could not separate charts by {need} texels")
    texels = np.ascontiguousarray(uv * np.float32([aw, ah]), np.float32)
    uv_idx = idx
    v2, idx, uv, aw, ah, charts, atlases = generate(
        lambda a: a.add_uv_mesh(texels, uv_idx), pad, 1.0, 0)
    vmap = vmap[v2]
else:
    raise SystemExit(f"could not separate charts by {need} texels")
head = dict(nv=len(vmap), nf=len(idx), w=aw, h=ah, pad=pad, charts=charts, atlases=atlases)
out.write(json.dumps(head).encode() + b"\n")
for a, t in ((vmap, np.uint32), (idx, np.uint32), (uv, np.float32)):
    out.write(np.ascontiguousarray(a, t).tobytes())
out.flush()
"""


def has_uvs(mesh) -> bool:
    """True when ``mesh.visual.uv`` exists, is (n_vertices, 2) and finite."""
    uv = getattr(mesh.visual, "uv", None)
    if uv is None:
        return False
    uv = np.asarray(uv)
    return uv.shape == (len(mesh.vertices), 2) and bool(np.isfinite(uv).all())


def needs_unwrap(mesh, mode: str) -> bool:
    """Whether ``mode`` ("auto" | "always" | "never") asks to unwrap ``mesh``."""
    if mode not in UNWRAP_MODES:
        raise UsageError(f"unwrap mode must be one of {', '.join(UNWRAP_MODES)}, not {mode!r}")
    return mode == "always" or (mode == "auto" and not has_uvs(mesh))


def _signal_name(num: int) -> str:
    try:
        return signal.Signals(num).name
    except ValueError:
        return str(num)


DEFAULT_HINT = "supply a low-poly mesh with UVs and use --unwrap never"


def _run_worker(header: dict, payload: bytes, timeout: float, n_faces: int, hint: str = DEFAULT_HINT):
    """Run the worker; return (reply header, reply bytes) or raise MeshbakeError (ending in ``hint``)."""
    proc = subprocess.Popen(
        [sys.executable, "-c", WORKER],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )
    try:
        data = json.dumps(header).encode() + b"\n" + payload
        out, err = proc.communicate(data, timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()  # reap: no zombie, pipes closed
        raise MeshbakeError(
            f"xatlas did not finish within {timeout:g} s while unwrapping {n_faces} faces; "
            f"{hint}, or raise --unwrap-timeout") from None
    except BaseException:  # e.g. KeyboardInterrupt: never leave the child running
        proc.kill()
        proc.wait()
        raise
    if proc.returncode < 0:
        raise MeshbakeError(
            f"xatlas crashed (signal {_signal_name(-proc.returncode)}) while unwrapping "
            f"{n_faces} faces; {hint}")
    if proc.returncode != 0:
        lines = err.decode(errors="replace").strip().splitlines() or ["no message"]
        raise MeshbakeError(
            f"xatlas failed (exit code {proc.returncode}) while unwrapping {n_faces} faces: "
            f"{lines[-1]}; {hint}")
    head, _, body = out.partition(b"\n")
    return json.loads(head), body


def unwrap(mesh, size=(1024, 1024), padding: int = 16, timeout: float = 120.0,
           hint: str | None = None):
    """UV-unwrap ``mesh`` with xatlas in a child process; see the module docstring."""
    import trimesh  # lazy: keeps `import meshbake.mesh.uv_unwrap` cheap for the CLI

    from meshbake.core import validate

    if not isinstance(mesh, trimesh.Trimesh):
        raise UsageError(f"unwrap needs a trimesh.Trimesh, got {type(mesh).__name__}")
    width, height = (validate.integer("size", s, 1, 1 << 16) for s in size)
    # Bounded work for xatlas: many charts that must sit far apart on a small map make its packer
    # spin for minutes (50 charts 16 texels apart on 64^2). Charts get at most 1/32 of the map.
    padding = min(validate.integer("padding", padding, 0), MAX_CHART_GAP, max(1, min(width, height) // 32))
    timeout = validate.number("unwrap timeout", timeout, positive=True)
    faces = np.asarray(mesh.faces)
    verts = np.asarray(mesh.vertices)
    if len(faces) == 0:
        raise InputError("cannot unwrap a mesh without faces")
    if not np.isfinite(verts).all():
        raise InputError("cannot unwrap a mesh with non-finite vertex positions")
    normals = np.asarray(mesh.vertex_normals)  # computed now if the input has none

    header = dict(nv=len(verts), nf=len(faces), size=[width, height], padding=int(padding),
                  pack_res=min(width, height, PACK_MAX_RES))
    payload = (np.ascontiguousarray(verts, np.float32).tobytes()
               + np.ascontiguousarray(faces, np.uint32).tobytes())
    t0 = time.perf_counter()
    head, body = _run_worker(header, payload, timeout, len(faces), hint or DEFAULT_HINT)
    seconds = time.perf_counter() - t0

    nv, nf = head["nv"], head["nf"]
    if nf != len(faces) or len(body) != 4 * nv + 12 * nf + 8 * nv or head["atlases"] != 1:
        raise MeshbakeError(f"xatlas returned an inconsistent result for {len(faces)} faces")
    vmap = np.frombuffer(body, np.uint32, nv, 0).astype(np.int64)
    new_faces = np.frombuffer(body, np.uint32, 3 * nf, 4 * nv).reshape(nf, 3).astype(np.int64)
    uv = np.frombuffer(body, np.float32, 2 * nv, 4 * nv + 12 * nf).reshape(nv, 2).astype(np.float64)
    uv[:, 1] = 1.0 - uv[:, 1]  # xatlas v points down (row 0 = v 0); OBJ v points up
    np.clip(uv, 0.0, 1.0, out=uv)  # float32 rounding only; xatlas keeps charts inside

    metadata = dict(mesh.metadata)
    metadata["unwrap_vmapping"] = vmap
    metadata["unwrap_info"] = dict(charts=head["charts"], atlas_size=(head["w"], head["h"]),
                                   xatlas_padding=head["pad"], seconds=seconds)
    return trimesh.Trimesh(
        vertices=verts[vmap], faces=new_faces, vertex_normals=normals[vmap],
        visual=trimesh.visual.TextureVisuals(uv=uv), metadata=metadata, process=False)
