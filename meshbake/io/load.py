"""Load a mesh file into one ``trimesh.Trimesh``, keeping authored data exactly.

Contract
- In: a path to OBJ, PLY, STL, OFF, glTF or GLB (or a ``trimesh.Trimesh`` /
  ``trimesh.Scene``, passed through the same checks).
- Out: a ``trimesh.Trimesh`` built with ``process=False``: vertices are never
  merged, so UV seams and split normals survive as authored. A scene is
  flattened (node transforms applied) into one mesh; its nodes' names and each
  face's node go in ``mesh.metadata["parts"]`` (bake groups, :mod:`meshbake.baking.groups`).
- Normals: the file's vertex normals when it has them; otherwise smooth,
  area-weighted vertex normals computed over vertices that share a position
  (so a triangle soup or UV seams still shade smooth). ``normals_authored``
  in ``mesh.metadata`` says which.
- What the mesh carries besides its shape (vertex colours, materials per
  face, textures; :mod:`meshbake.io.surface`) is ``mesh.metadata["surface"]``,
  kept through the flattening of a scene.
- UVs of a scene whose parts do not all have them: the parts without get UV
  (0, 0) and ``mesh.metadata["uv_missing"]`` is a (F,) bool array, True for
  the faces whose corners have no authored UVs (readers of other formats set
  the same key). No part with UVs: no UVs and no key. Kept through every
  path here (a copy, a scene, several files joined by :mod:`meshbake.baking.groups`).
- Tangents: a glTF's ``TANGENT`` (:mod:`meshbake.io.gltf_read`) is
  ``mesh.metadata["tangents"]``, (V, 4) float64, NaN rows for the vertices of
  parts without one (no part with one: no key); kept through the flattening
  and joining like the normals. :func:`file_tangents` reads it.
- Errors: ``InputError`` with a one-line message naming the file for a
  missing, empty or undecodable file, no faces, or non-finite coordinates.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from meshbake.core import validate
from meshbake.core.errors import InputError
from meshbake.core.paths import regular_file
from meshbake.mesh.normals import smooth_normals

if TYPE_CHECKING:  # annotations only: imported where used, not at start-up
    import trimesh

SUPPORTED = (".obj", ".ply", ".stl", ".off", ".gltf", ".glb")


def load_mesh(source, role: str = "mesh", progress=None) -> trimesh.Trimesh:
    """Load ``source`` (path or trimesh object) as one mesh; ``role`` names it in errors.

    ``progress``: a bar for a large OBJ on a terminal (None), always (True) or never (False).
    """
    import trimesh

    validate.mesh_source(role, source)
    if isinstance(source, (trimesh.Trimesh, trimesh.Scene)):
        name = f"{role} mesh"
        mesh = _flatten(source, name)
    else:
        path = Path(os.fspath(source))
        name = path.name
        mesh = _flatten(_read(path, progress), name)
    check_mesh(mesh, name)
    _ensure_normals(mesh)
    mesh.metadata["name"] = name
    return mesh


def _read(path: Path, progress=None):
    import trimesh

    regular_file(path, "mesh file")  # a FIFO or device could block the read forever
    if path.stat().st_size == 0:
        raise InputError(f"{path}: file is empty")
    ext = path.suffix.lower()
    if ext not in SUPPORTED:
        raise InputError(f"{path}: unsupported mesh format '{ext}' (use {', '.join(SUPPORTED)})")
    if ext == ".obj":  # large sculpts: trimesh's OBJ reader is ~10x slower (see obj_fast)
        from .obj import load_obj_mesh

        return load_obj_mesh(path, progress)
    if ext == ".ply":  # before trimesh allocates what the header declares
        from .ply_check import check_ply_size

        check_ply_size(path)
    if ext in (".gltf", ".glb"):
        return _gltf_scene(path)
    if ext == ".stl":
        _check_binary_stl(path)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            # process=False: no merging, no normal recomputation. Not maintain_order:
            # for OBJ it keeps one UV per position and so scrambles UV seams.
            loaded = trimesh.load(str(path), process=False)
    except Exception as exc:  # trimesh raises many types on garbage input
        kind = f"malformed {ext[1:].upper()} file" if ext in (".ply", ".off", ".stl") else "could not read mesh"
        raise InputError(f"{path}: {kind} ({_short(exc)})") from exc
    if ext == ".ply" and len(getattr(loaded, "faces", ())) == 0:
        declared = _ply_face_count(path)
        if declared:
            raise InputError(f"{path}: malformed PLY file (its header declares {declared} faces, none could be read)")
    return loaded


def _ply_face_count(path: Path) -> int:
    """The face count a PLY header declares (0 when it declares none or has no readable header)."""
    head = _peek(path, 1 << 16)
    end = head.find(b"end_header")
    for line in head[:end if end >= 0 else 0].decode("latin-1").splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[:2] == ["element", "face"] and parts[2].isdigit():
            return int(parts[2])
    return 0


def _gltf_scene(path: Path):
    """meshbake's own strict glTF reader (trimesh drops UVs without a material and ignores sparse data)."""
    from .gltf_read import read_gltf

    parts = read_gltf(path)
    if not parts:
        raise InputError(f"{path}: mesh has no faces")
    meshes = [_make(p.vertices, p.faces, p.uv, p.normals) for p in parts]
    for mesh, part in zip(meshes, parts):
        if part.surface is not None:
            mesh.metadata["surface"] = part.surface
        if part.tangents is not None:
            mesh.metadata["tangents"] = part.tangents
    return _merged(_with_parts(concatenate_meshes(meshes), meshes, [p.name for p in parts]), path.name)


def _merged(mesh, name: str):
    """Warn (once per file) when a scene of 2+ mesh nodes became one mesh."""
    count = len(mesh.metadata["parts"]["names"])
    if count > 1:
        warnings.warn(f"{name}: {count} nodes merged into one mesh (bake groups: --match)", stacklevel=3)
    return mesh


def _with_parts(mesh, meshes, names):
    """``mesh`` (the concatenation of ``meshes``) with its parts in ``metadata["parts"]``:
    part names (same name, same part) and each face's part index (see meshbake.baking.groups)."""
    unique = list(dict.fromkeys(names))
    index = np.array([unique.index(n) for n in names], dtype=np.int32)
    labels = np.repeat(index, [len(m.faces) for m in meshes])
    mesh.metadata["parts"] = {"names": unique, "labels": labels}
    return mesh


def _check_binary_stl(path: Path) -> None:
    """A binary STL is 84 bytes + 50 per triangle: say so when the file is cut short."""
    size = path.stat().st_size
    head = _peek(path, 4096)
    if head[:5].lower() == b"solid" and b"facet" in head:
        return  # ASCII STL: trimesh parses it
    if len(head) < 84:
        raise InputError(f"{path}: truncated binary STL ({size} bytes, the header alone is 84)")
    count = int.from_bytes(head[80:84], "little")
    if size < 84 + 50 * count:
        raise InputError(f"{path}: truncated binary STL (declares {count} triangles, "
                         f"the file holds {(size - 84) // 50})")


def _peek(path: Path, n: int) -> bytes:
    with open(path, "rb") as f:
        return f.read(n)


def _short(exc: Exception) -> str:
    text = str(exc).strip().splitlines()
    return (text[0] if text else type(exc).__name__)[:160]


def _flatten(obj, name: str) -> trimesh.Trimesh:
    import trimesh

    if isinstance(obj, trimesh.Scene):
        geoms = _scene_meshes(obj)
        if not geoms:
            raise InputError(f"{name}: mesh has no faces")
        return _merged(_with_parts(concatenate_meshes(geoms), geoms, [g.metadata["part_name"] for g in geoms]), name)
    if isinstance(obj, trimesh.Trimesh):
        mesh = _copy(obj)
        keep = ("obj_runs", "parts", "uv_missing", "tangents")
        mesh.metadata.update({k: obj.metadata[k] for k in keep if k in obj.metadata})
        _keep_surface(mesh, obj)
        return mesh
    if isinstance(obj, trimesh.PointCloud) or obj is None or not hasattr(obj, "faces"):
        raise InputError(f"{name}: mesh has no faces")
    raise InputError(f"{name}: contains no triangle mesh (got {type(obj).__name__})")


def _scene_meshes(scene: trimesh.Scene) -> list:
    """Each mesh instance of a scene in world space, authored normals carried along.

    ``Scene.dump`` would drop the file's normals when it applies the node transforms.
    """
    import trimesh

    out = []
    for node in scene.graph.nodes_geometry:
        matrix, geom_name = scene.graph[node]
        geom = scene.geometry.get(geom_name)
        if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
            continue
        m = np.asarray(matrix, dtype=np.float64)
        vertices = np.asarray(geom.vertices) @ m[:3, :3].T + m[:3, 3]
        normals = _authored_normals(geom)
        faces = np.asarray(geom.faces, dtype=np.int64)
        if normals is not None:
            normals = normals @ np.linalg.inv(m[:3, :3])  # inverse transpose, row vectors
        if np.linalg.det(m[:3, :3]) < 0:
            faces = faces[:, ::-1]  # a mirroring node flips the winding
        out.append(_keep_surface(_make(vertices, faces, _uv(geom), normals), geom))
        out[-1].metadata["part_name"] = str(node)
        if "uv_missing" in geom.metadata:
            out[-1].metadata["uv_missing"] = geom.metadata["uv_missing"]
    return out


def _keep_surface(mesh, source):
    """Carry the colours and materials of ``source`` (see :mod:`meshbake.io.surface`) onto ``mesh``."""
    from .surface import from_trimesh

    surface = source.metadata.get("surface") if hasattr(source, "metadata") else None
    surface = surface if surface is not None else from_trimesh(source)
    if surface is not None:
        mesh.metadata["surface"] = surface
    return mesh


def _authored_normals(mesh: trimesh.Trimesh):
    # trimesh keeps file normals in its cache; reading the property would compute them.
    normals = mesh._cache.cache.get("vertex_normals")
    if normals is None or len(normals) != len(mesh.vertices):
        return None
    return np.asarray(normals, dtype=np.float64)


def _uv(mesh: trimesh.Trimesh):
    uv = getattr(mesh.visual, "uv", None)
    if uv is None or len(uv) != len(mesh.vertices):
        return None
    return np.asarray(uv, dtype=np.float64)


def _make(vertices, faces, uv, normals) -> trimesh.Trimesh:
    import trimesh

    visual = trimesh.visual.TextureVisuals(uv=uv) if uv is not None else None
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, visual=visual, process=False, validate=False)
    mesh.metadata["normals_authored"] = normals is not None
    if normals is not None:
        mesh.vertex_normals = normals
    return mesh


def _copy(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    return _make(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64),
                 _uv(mesh), _authored_normals(mesh))


def concatenate_meshes(geoms) -> trimesh.Trimesh:
    if len(geoms) == 1:
        return geoms[0]
    # Normals only when every part has them, so indices stay aligned; UVs per part (uv_missing).
    uvs = [_uv(g) for g in geoms]
    normals = [_authored_normals(g) for g in geoms]
    offsets = np.cumsum([0] + [len(g.vertices) for g in geoms])[:-1]
    vertices = np.concatenate([g.vertices for g in geoms])
    faces = np.concatenate([g.faces + o for g, o in zip(geoms, offsets)])
    uv, missing = _join_uvs(geoms, uvs)
    nrm = np.concatenate(normals) if all(n is not None for n in normals) else None
    mesh = _make(vertices, faces, uv, nrm)
    if missing is not None:
        mesh.metadata["uv_missing"] = missing
    if any(file_tangents(g) is not None for g in geoms):
        mesh.metadata["tangents"] = np.concatenate([_tangents_or_nan(g) for g in geoms])
    if any("surface" in g.metadata for g in geoms):  # every part keeps its materials
        from .surface import concatenate, surface_of

        mesh.metadata["surface"] = concatenate([(surface_of(g), len(g.vertices), u) for g, u in zip(geoms, uvs)])
    return mesh


def file_tangents(mesh) -> np.ndarray | None:
    """The (V, 4) TANGENT the file gave (NaN rows where a part had none), or None."""
    t = mesh.metadata.get("tangents")
    return np.asarray(t, dtype=np.float64) if t is not None and len(t) == len(mesh.vertices) else None


def _tangents_or_nan(mesh) -> np.ndarray:
    t = file_tangents(mesh)
    return t if t is not None else np.full((len(mesh.vertices), 4), np.nan)


def uv_missing(mesh) -> np.ndarray | None:
    """The (F,) "no authored UVs" mask of a loaded mesh (see the contract), or None when none is missing."""
    m = mesh.metadata.get("uv_missing")
    return np.asarray(m, dtype=bool) if m is not None and len(m) == len(mesh.faces) else None


def _join_uvs(geoms, uvs) -> tuple:
    """(UVs of the joined parts or None, (F,) uv_missing or None): zeros where a part has none."""
    if all(u is None for u in uvs):
        return None, None
    values, missing = [], []
    for g, u in zip(geoms, uvs):
        values.append(np.zeros((len(g.vertices), 2)) if u is None else u)
        own = uv_missing(g) if u is not None else None
        missing.append(np.full(len(g.faces), u is None) if own is None else own)
    missing = np.concatenate(missing)
    return np.concatenate(values), missing if missing.any() else None


def check_mesh(mesh: trimesh.Trimesh, name: str) -> None:
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    if v.ndim != 2 or v.shape[1] != 3 or v.dtype.kind not in "fiu":
        raise InputError(f"{name}: vertices must have 3 numeric coordinates, got shape {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or (len(f) and f.dtype.kind not in "iu"):
        raise InputError(f"{name}: faces must be triangles of vertex indices, got shape {f.shape}")
    if len(mesh.faces) == 0:
        raise InputError(f"{name}: mesh has no faces")
    if not np.isfinite(mesh.vertices).all():
        raise InputError(f"{name}: mesh has NaN or infinite vertex coordinates")
    if mesh.faces.min() < 0 or mesh.faces.max() >= len(mesh.vertices):
        raise InputError(f"{name}: face indices out of range")
    uv = _uv(mesh)
    if uv is not None and not np.isfinite(uv).all():
        raise InputError(f"{name}: mesh has NaN or infinite UV coordinates")


def _ensure_normals(mesh: trimesh.Trimesh) -> None:
    normals = _authored_normals(mesh)
    if normals is None:
        mesh.metadata["normals_authored"] = False
        mesh.vertex_normals = smooth_normals(mesh.vertices, mesh.faces)
        return
    lengths = np.linalg.norm(normals, axis=1)
    bad = ~(np.isfinite(lengths) & (lengths > 1e-12))
    normals = normals / np.where(bad, 1.0, lengths)[:, None]
    if bad.any():  # zero or NaN normals in the file: only those are recomputed
        normals[bad] = smooth_normals(mesh.vertices, mesh.faces)[bad]
        mesh.metadata["normals_repaired"] = int(bad.sum())
    mesh.vertex_normals = normals
