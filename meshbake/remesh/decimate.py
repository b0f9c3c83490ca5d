"""Decimate a mesh by quadric edge collapse.

Contract
- ``decimate(mesh, faces=None, ratio=None, decimator="fast", keep_boundary=False,
  keep_topology=False) -> trimesh.Trimesh``. ``mesh`` is a path or a trimesh
  mesh (read with ``meshbake.load_mesh``). Give exactly one of ``faces``, the
  target triangle count (4 to the input's count), or ``ratio`` in (0, 1), the
  fraction of the input's triangles to keep.
- Vertices that share a position are welded first: UV seams and split normals
  would otherwise be borders the decimator keeps or tears open. UVs are
  dropped (a decimated mesh is unwrapped again). The result is a new mesh
  (``process=False``) with welded vertices and smooth, area-weighted vertex
  normals; ``metadata["decimate"]`` holds the decimator, triangle counts, the
  input's and the output's topology, the seconds taken and ``warnings`` (a list:
  the decimator stopped more than 5% above the target, and what held it back:
  separate parts, border and non-manifold edges).
- Decimators: "fast" (default) is fast-simplification (MIT, a dependency);
  "meshlab" is pymeshlab's quadric edge collapse (GPL-3.0, the optional
  extra ``meshbake[meshlab]``, used through ``meshbake.remesh.meshlab`` only).
  ``keep_boundary`` keeps border vertices where they are.
- Topology: a closed manifold (watertight, consistently wound) input gives a
  closed manifold output with the same components and genus; with
  ``keep_topology`` any input keeps its components, Euler characteristic and
  border loops. The result is checked (``meshbake.mesh.topology``); when the
  decimator breaks it, meshbake drops degenerate and repeated faces and, if
  that is not enough, decimates again more gently (fast: lower
  aggressiveness; meshlab: its preserve-topology option), then gives up with
  a ``MeshbakeError``.
- Errors: ``UsageError`` for invalid ``faces`` / ``ratio`` / ``decimator``,
  ``InputError`` for an unreadable mesh or one without faces,
  ``MeshbakeError`` for a missing pymeshlab or a topology that cannot be kept.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from meshbake.core import validate
from meshbake.core.errors import MeshbakeError, UsageError
from meshbake.io.load import check_mesh, load_mesh
from meshbake.mesh.normals import position_groups, smooth_normals
from meshbake.mesh.topology import clean_faces, describe

DECIMATORS = ("fast", "meshlab")
MIN_FACES = 4  # a tetrahedron: the smallest closed mesh
FAST_AGGRESSIVENESS = (7.0, 3.0, 1.0)  # fast-simplification's default first, then gentler retries
_FAST_LOCK = threading.Lock()  # fast-simplification keeps the mesh in module-global C++ state


def decimate(mesh, faces: int | None = None, ratio: float | None = None, decimator: str = "fast",
             keep_boundary: bool = False, keep_topology: bool = False):
    """Quadric edge-collapse decimation; see the module contract."""
    validate.mesh_source("mesh", mesh)
    run = _decimator(validate.choice("decimator", decimator, DECIMATORS))
    if (faces is None) == (ratio is None):
        raise UsageError("decimate: give either a target face count or a ratio (exactly one)")
    if ratio is not None and not 0.0 < validate.number("decimate: ratio", ratio) < 1.0:
        raise UsageError(f"decimate: ratio must be between 0 and 1 (exclusive), got {ratio}")
    if faces is not None:
        faces = validate.integer("decimate: face count", faces, lo=MIN_FACES)
    for flag, value in (("keep_boundary", keep_boundary), ("keep_topology", keep_topology)):
        if not isinstance(value, (bool, np.bool_)):
            raise UsageError(f"decimate: {flag} must be True or False, got {value!r}")
    start = time.perf_counter()
    loaded = _read(mesh)
    name = loaded.metadata.get("name", "mesh")
    vertices, tris = weld(loaded.vertices, loaded.faces)
    target = int(faces) if faces is not None else int(round(ratio * len(tris)))
    if faces is not None and target > len(tris):
        raise UsageError(f"{name}: cannot decimate to {target:,} triangles: the mesh has {len(tris):,}")
    if target < MIN_FACES:
        raise UsageError(f"{name}: a ratio of {ratio} leaves {target} triangles; at least {MIN_FACES} are needed")
    before = describe(tris, pinches=False)  # pinched vertices, the costliest part, only if needed below
    for attempt, gentler in enumerate(_attempts(decimator, keep_topology)):
        out_v, out_f = run(vertices, tris, target, keep_boundary, keep_topology or attempt > 0, gentler)
        out_v, out_f = compact(out_v, clean_faces(out_f))
        after = describe(out_f)
        if attempt == 0 and after.signature != before.signature:
            before = describe(tris)
        if not (keep_topology or before.closed_manifold) or after.signature == before.signature:
            break
    else:
        raise MeshbakeError(f"{name}: decimating to {target:,} triangles changed the topology "
                            f"({before.summary()} in, {after.summary()} out); ask for more triangles or try "
                            f"--decimator {'meshlab' if decimator == 'fast' else 'fast'}")
    return _result(out_v, out_f, loaded, dict(
        decimator=decimator, faces_in=len(tris), faces_target=target, faces_out=len(out_f), attempts=attempt + 1,
        topology_in=before.summary(), topology_out=after.summary(), seconds=time.perf_counter() - start,
        warnings=short_of_target(name, target, len(out_f), after)))


SHORT_OF_TARGET = 0.05  # a result more than this fraction above the target count is a warning


def short_of_target(name: str, target: int, reached: int, topology) -> list:
    """[a warning] when the decimator stopped well above ``target`` triangles, saying what held it back."""
    if reached <= max(target * (1 + SHORT_OF_TARGET), target + 2):
        return []
    why = [f"{n:,} {what}" for n, what in ((topology.components, "separate parts"),
                                           (topology.boundary_edges, "border edges"),
                                           (topology.nonmanifold_edges, "non-manifold edges")) if n]
    return [f"{name}: decimation stopped at {reached:,} triangles, short of the {target:,} asked: "
            f"the mesh's topology ({', '.join(why)}) limits what can collapse (each closed part keeps at least "
            f"{MIN_FACES} triangles)"]


def weld(vertices: np.ndarray, faces: np.ndarray) -> tuple:
    """(vertices, faces) with one vertex per distinct position, in the input's order, and no degenerate face."""
    group, first = position_groups(vertices, return_first=True)
    # Groups come in hash order; number them by their first vertex instead. The input's order is
    # its memory locality: in hash order the decimator itself runs ~2x slower on 5M triangles.
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    # Repeated faces are left: they only make the input non-manifold, which the check sees.
    return compact(np.asarray(vertices, dtype=np.float64)[first[order]],
                   clean_faces(rank[group][faces], repeats=False))


def compact(vertices: np.ndarray, faces: np.ndarray) -> tuple:
    """Drop the vertices no face uses, renumbering the faces."""
    used = np.zeros(len(vertices), dtype=bool)
    used[faces] = True
    if used.all():  # the usual case: no renumbering pass over every corner
        return np.asarray(vertices), np.asarray(faces)
    return np.asarray(vertices)[used], (np.cumsum(used) - 1)[faces]


def _read(mesh):
    import trimesh

    if isinstance(mesh, trimesh.Trimesh):  # checked as load_mesh would, without its normals (dropped here)
        check_mesh(mesh, mesh.metadata.get("name", "mesh"))
        return mesh
    return load_mesh(mesh, "mesh")


def _decimator(decimator: str):
    if decimator == "fast":
        import fast_simplification  # noqa: F401 - fail here, before any work, if it is missing

        return _fast
    from . import meshlab  # "meshlab" (validate.choice allowed nothing else)

    meshlab.require()
    return meshlab.quadric_edge_collapse


def _attempts(decimator: str, keep_topology: bool):
    # fast retries with a lower aggressiveness; meshlab once more with preserve-topology on (if it was off).
    return FAST_AGGRESSIVENESS if decimator == "fast" else (None,) if keep_topology else (None, None)


def _fast(vertices, faces, target, keep_boundary, keep_topology, aggressiveness):
    import fast_simplification

    del keep_topology  # fast-simplification has no such option: the result is checked instead
    with _FAST_LOCK:
        v, f = fast_simplification.simplify(np.ascontiguousarray(vertices, dtype=np.float64),
                                            np.ascontiguousarray(faces, dtype=np.int64), target_count=target,
                                            agg=aggressiveness, preserve_border=keep_boundary)
    return np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)


def _result(vertices, faces, source, info: dict):
    import trimesh

    metadata = {"name": source.metadata.get("name", "mesh"), "decimate": info}
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False, metadata=metadata)
    mesh.vertex_normals = smooth_normals(vertices, faces)
    mesh.metadata["normals_authored"] = False
    return mesh

