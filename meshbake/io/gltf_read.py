"""Read the triangle geometry of a glTF 2.0 file (.gltf or .glb), strictly.

Contract
- ``read_gltf(path) -> list[Part]``: one ``Part`` per triangle primitive of
  every mesh instance reachable from the default scene (or every root node
  when there is no scene), in world space: ``vertices`` (N, 3) float64,
  ``faces`` (M, 3) int64, ``uv`` (N, 2) or None in the OBJ convention (v up:
  v = 1 - glTF's t), ``normals`` (N, 3) or None, ``name`` (node or mesh),
  ``surface``: its material and ``COLOR_0`` (:mod:`meshbake.io.gltf_materials`),
  ``tangents`` (N, 4) the file's ``TANGENT`` in world space (xyz through the
  node's matrix, unit; w = +-1, negated under a mirroring node) or None (none,
  or not a finite VEC4 per vertex).
  UVs are kept whether or not the primitive has a material.
- Further UV sets: TEXCOORD_1..n are kept (in ``surface.texcoords``) only when
  the primitive's material has a texture that reads them (``texCoord`` or a
  KHR_texture_transform ``texCoord``), so memory stays one UV set per vertex
  in the usual file; a set a texture names but the primitive lacks is zeros,
  marked missing (that texture is not sampled there).
- Quantized UVs (KHR_mesh_quantization: integer TEXCOORD_0, normalized or
  not): the rule, the renderer's, is that ``uv`` is TEXCOORD_0 through the
  transform of the material's baseColorTexture (else its first texture that
  reads set 0; :meth:`Materials.restore`), so a quantized low is baked in the
  layout a viewer shows; the raw set then goes in ``surface.texcoords[0]``,
  which is what the textures of a quantized high read (each through its own
  transform). Float UVs are never transformed: their textures apply their
  transforms when sampled.
- Accessors are decoded (:mod:`meshbake.io.gltf_container`) as the specification says: every component type,
  ``normalized`` integers, ``byteStride``, and **sparse** substitution.
  Triangle strips and fans are converted; points and lines are skipped (a
  file that holds only those is an error naming the modes found).
- The files read are exactly ``resources(path)``: the GLB or .gltf itself
  and its buffers (a ``data:`` URI, the GLB's BIN chunk, or a relative URI
  to a regular file), and the image files of base-colour textures (read only
  when a bake needs them, by the same rules).
- Errors (``InputError``, one line naming the file): not JSON / not glTF 2,
  a required extension meshbake cannot decode (Draco, meshopt, ...; a
  required material extension is an error only for the maps that read
  materials: ``surface.required``), a
  buffer URI that is absolute, remote or not a regular file, an accessor or
  buffer view that reads past its buffer, a node cycle, bad indices.
- Nothing is allocated from a declared size before that size is checked
  against the bytes actually present.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from meshbake.core.errors import InputError
from meshbake.mesh.uv_transform import apply

from .gltf_container import Accessors, GltfError, buffer_uri, check_extensions, listed, read_buffers, read_document
from .gltf_materials import MaterialError, Materials, image_files, required_errors, vertex_colors
from .surface import Surface

_MODES = {0: "POINTS", 1: "LINES", 2: "LINE_LOOP", 3: "LINE_STRIP"}


@dataclass
class Part:
    name: str
    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray | None
    normals: np.ndarray | None
    surface: object = None
    texcoords: dict | None = None
    tangents: np.ndarray | None = None


def resources(path) -> list:
    """The external buffer files ``read_gltf`` reads for ``path`` (empty for a self-contained file)."""
    path = Path(path)
    try:
        gltf, _ = read_document(path)
        return [buffer_uri(path, b["uri"]) for b in listed(gltf, "buffers")
                if isinstance(b.get("uri"), str) and not b["uri"].startswith("data:")] + image_files(path, gltf)
    except (GltfError, MaterialError, OSError, AttributeError, TypeError):
        return []


def local_matrix(node) -> np.ndarray:
    if "matrix" in node:
        m = np.asarray(node["matrix"], dtype=np.float64)
        if m.shape != (16,):
            raise GltfError("node matrix must have 16 numbers")
        return m.reshape(4, 4).T  # glTF stores column-major
    t = np.asarray(node.get("translation", (0, 0, 0)), dtype=np.float64)
    x, y, z, w = np.asarray(node.get("rotation", (0, 0, 0, 1)), dtype=np.float64)
    s = np.asarray(node.get("scale", (1, 1, 1)), dtype=np.float64)
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    m = np.eye(4)
    m[:3, :3] = r * s
    m[:3, 3] = t
    return m


def _instances(gltf):
    """(node index, world matrix) of every node, walking from the scene roots; cycles are errors."""
    nodes = listed(gltf, "nodes")
    scenes = listed(gltf, "scenes")
    if scenes:
        scene = gltf.get("scene", 0)
        if not isinstance(scene, int) or not 0 <= scene < len(scenes):
            raise GltfError(f"scene {scene!r} does not exist")
        roots = scenes[scene].get("nodes", [])
    else:
        children = {c for n in nodes for c in n.get("children", [])}
        roots = [i for i in range(len(nodes)) if i not in children]
    stack = [(r, np.eye(4), ()) for r in roots]
    seen = 0
    while stack:
        index, parent, path = stack.pop()
        if not isinstance(index, int) or not 0 <= index < len(nodes):
            raise GltfError(f"node {index!r} does not exist")
        if index in path:
            raise GltfError(f"node {index} is its own ancestor (a cycle in the node hierarchy)")
        seen += 1
        if seen > 4 * len(nodes) + 16:  # a node with many parents can multiply instances without bound
            raise GltfError("node hierarchy shares nodes between parents (not a tree)")
        world = parent @ local_matrix(nodes[index])
        yield index, world
        stack.extend((c, world, path + (index,)) for c in nodes[index].get("children", []))


def _triangles(prim, acc, n_vertices):
    mode = prim.get("mode", 4)
    idx = acc.get(prim["indices"])[:, 0].astype(np.int64) if "indices" in prim else np.arange(n_vertices)
    if mode == 4:
        return idx[:len(idx) - len(idx) % 3].reshape(-1, 3)
    if mode == 5:  # strip: alternate winding
        k = np.arange(max(len(idx) - 2, 0))
        tri = np.stack([idx[k], idx[k + 1], idx[k + 2]], axis=1)
        tri[1::2] = tri[1::2][:, [1, 0, 2]]
        return tri
    if mode == 6:
        k = np.arange(1, max(len(idx) - 1, 1))
        return np.stack([np.full(len(k), idx[0]), idx[k], idx[k + 1]], axis=1) if len(idx) >= 3 else None
    return None  # points and lines have no faces


def _parts(path, gltf, acc, materials, skipped) -> list:
    meshes, nodes = listed(gltf, "meshes"), listed(gltf, "nodes")
    required = required_errors(path, gltf)
    out = []
    for index, world in _instances(gltf):
        node = nodes[index]
        if "mesh" not in node:
            continue
        m = node["mesh"]
        if not isinstance(m, int) or not 0 <= m < len(meshes):
            raise GltfError(f"node {index} names a missing mesh {m!r}")
        name = node.get("name") or meshes[m].get("name") or f"node{index}"
        for prim in meshes[m].get("primitives", []):
            part = _primitive(prim, acc, world, name, materials)
            if part is None:
                skipped.add(prim.get("mode", 4))
                continue
            mat = prim.get("material")
            part.surface = Surface([materials.get(mat)], np.zeros(len(part.faces), np.int32),
                                   vertex_colors(acc, prim.get("attributes", {}), len(part.vertices)),
                                   materials.problems(mat), part.texcoords, list(required))
            out.append(part)
    return out


def _texcoord(acc, attrs, k, n):
    """(TEXCOORD_k (n, 2) in meshbake's convention or None, whether it is stored as integers)."""
    key = f"TEXCOORD_{k}"
    if key not in attrs:
        return None, False
    uv = acc.get(attrs[key]).astype(np.float64)
    if uv.shape != (n, 2):
        return None, False
    return np.stack([uv[:, 0], 1.0 - uv[:, 1]], axis=1), acc.items[attrs[key]].get("componentType") != 5126


def _uv_sets(prim, acc, n, n_faces, materials):
    """(the mesh's UVs or None, {set: (UVs, missing)}) of a primitive (see the contract)."""
    attrs, mat = prim.get("attributes", {}), prim.get("material")
    uv, quantized = _texcoord(acc, attrs, 0, n)
    sets = {}
    if uv is not None and quantized and mat is not None:
        restore = materials.restore(mat)
        if restore is not None:
            sets[0] = (uv.astype(np.float32), None)
            uv = apply(restore, uv.T).T
    for k in sorted(materials.uv_sets(mat)) if mat is not None else ():
        values, _ = _texcoord(acc, attrs, k, n)
        sets[k] = (values.astype(np.float32), None) if values is not None else \
            (np.zeros((n, 2), np.float32), np.ones(n_faces, bool))
    return uv, sets


def _primitive(prim, acc, world, name, materials):
    attrs = prim.get("attributes", {})
    if "POSITION" not in attrs:
        return None
    if "KHR_draco_mesh_compression" in (prim.get("extensions") or {}) and \
            "bufferView" not in acc.items[attrs["POSITION"]]:
        raise GltfError("uses KHR_draco_mesh_compression, which meshbake cannot decode "
                   "(export the mesh without compression)")
    v = acc.get(attrs["POSITION"]).astype(np.float64)
    if v.shape[1] != 3:
        raise GltfError("POSITION must be VEC3")
    faces = _triangles(prim, acc, len(v))
    if faces is None or len(faces) == 0:
        return None
    if faces.min() < 0 or faces.max() >= len(v):
        raise GltfError(f"{name}: vertex indices out of range")
    uv, sets = _uv_sets(prim, acc, len(v), len(faces), materials)
    nrm = acc.get(attrs["NORMAL"]).astype(np.float64) if "NORMAL" in attrs else None
    if nrm is not None and nrm.shape != (len(v), 3):
        nrm = None
    lin = world[:3, :3]
    vertices = v @ lin.T + world[:3, 3]
    if nrm is not None:
        with np.errstate(all="ignore"):
            nrm = nrm @ np.linalg.pinv(lin)  # inverse transpose, row vectors
    if np.linalg.det(lin) < 0:
        faces = faces[:, ::-1]  # a mirroring transform flips the winding
    return Part(name, vertices, np.ascontiguousarray(faces), uv, nrm, texcoords=sets,
                tangents=_tangents(acc, attrs, len(v), lin))


def _tangents(acc, attrs, n, lin):
    """The primitive's TANGENT in world space (see the contract), or None."""
    if "TANGENT" not in attrs:
        return None
    t = np.asarray(acc.get(attrs["TANGENT"]), dtype=np.float64)
    if t.shape != (n, 4) or not np.isfinite(t).all():
        return None
    xyz = t[:, :3] @ lin.T
    length = np.linalg.norm(xyz, axis=1, keepdims=True)
    xyz = xyz / np.where(length > 0, length, 1.0)
    w = np.where(t[:, 3] < 0, -1.0, 1.0) * (-1.0 if np.linalg.det(lin) < 0 else 1.0)
    return np.column_stack([xyz, w])


def _only_lines(path, skipped) -> InputError:
    names = [_MODES[m] for m in sorted(skipped) if m in _MODES]
    return InputError(f"{path}: holds only {' and '.join(names)} primitives, no triangles")


def read_gltf(path) -> list:
    path = Path(path)
    try:
        gltf, binary = read_document(path)
        check_extensions(gltf)
        acc = Accessors(gltf, read_buffers(path, gltf, binary))
        skipped = set()
        parts = _parts(path, gltf, acc, Materials(path, gltf, acc), skipped)
    except (GltfError, MaterialError) as exc:
        raise InputError(f"{path}: {exc}") from None
    except (KeyError, IndexError, TypeError, ValueError, AttributeError, OverflowError) as exc:
        raise InputError(f"{path}: malformed glTF ({type(exc).__name__}: {exc})") from None
    if not parts and any(m in _MODES for m in skipped):
        raise _only_lines(path, skipped)
    return parts
