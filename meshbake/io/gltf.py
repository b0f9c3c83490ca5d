"""Write and read glTF 2.0 binaries (GLB) holding one textured, tangent-space mesh.

``encode_glb(positions, normals, uvs, tangents, faces, normal_texture_png=None, name="meshbake", textures=None) -> bytes``
    positions (V,3), normals (V,3), uvs (V,2) in the OBJ/trimesh convention (v runs UP,
    v=0 is the bottom row of the image), tangents (V,4) (xyz + w = handedness +-1),
    faces (F,3) int.  Returns a glTF 2.0 binary with one mesh, one primitive with
    POSITION (with accessor min/max, as the spec requires), NORMAL, TEXCOORD_0, TANGENT,
    indices (uint16 when V < 65536, else uint32), one node, one scene, and a material
    (pbrMetallicRoughness with a plain base colour, metallicFactor 0, roughnessFactor 0.5)
    whose ``normalTexture`` is the embedded PNG (image with bufferView + mimeType
    "image/png", a texture, a sampler with linear filtering and repeat wrapping) when
    ``normal_texture_png`` (bytes) is given.  ``textures`` {material slot: PNG bytes}
    fills more slots the same way ("normalTexture", "occlusionTexture" (read from
    its red channel), "baseColorTexture" (factor 1), "metallicRoughnessTexture"
    (factors 1), "emissiveTexture" (emissiveFactor [1, 1, 1]: the texture holds
    the product)), one image and texture per distinct PNG: slots given the same
    bytes (an ORM texture) share one. ``material`` {glTF key: value} adds
    properties to the material (alphaMode, alphaCutoff, doubleSided).
    glTF's texcoord t runs DOWNWARD, so TEXCOORD_0 = (u, 1 - v).  The handedness w is
    NOT changed by that flip (see the comment in ``encode_glb``).
    Normals and tangent xyz are normalised to unit length in float32 (the validator
    rejects non-unit ones; zero/non-finite vectors become +Z resp. +X), w is written as
    exactly +-1.0 (sign of the input; 0 -> +1).  Buffer views are 4-byte aligned, the JSON
    chunk is padded with spaces, the BIN chunk with zeros, bufferView targets are set
    for vertex/index data (34962/34963) and not for the image.  asset.generator is
    "meshbake".  ``parts`` [(name, face indices)] writes one mesh and one node per part,
    named, their primitives sharing the vertex accessors (the low's bake groups stay
    separate objects in a DCC); None writes one mesh and node named ``name``.  Bad array shapes, out-of-range faces or non-PNG bytes raise ValueError.

``write_glb(path, ...same args...) -> Path``
    ``encode_glb`` written atomically with ``meshbake.core.atomic.write_bytes``.

``read_glb(path) -> dict``
    A small reader for the first primitive of the first mesh of a GLB (a plain JSON
    .gltf is accepted too), joined by the primitives of later meshes that share its
    attribute accessors (the parts ``encode_glb`` writes).  Returns numpy arrays "POSITION", "NORMAL", "TEXCOORD_0",
    "TANGENT" (those present; float32, TEXCOORD_0 exactly as stored, i.e. t downward),
    "indices" (F,3) int64 (sequential when the primitive has none), "normal_texture_png"
    (the raw bytes of the material's normalTexture image, or None), "occlusion_texture_png"
    (likewise for its occlusionTexture; "base_color_texture_png",
    "metallic_roughness_texture_png", "emissive_texture_png" for those) and "node_matrix"
    (4x4 float64 world transform of the first node holding the mesh, composed up the
    node hierarchy from matrix or TRS; identity when no node holds it).
    Documents, buffers, accessors (strided views, sparse, normalized ints) and images are
    decoded by :mod:`meshbake.io.gltf_read`, with its rules: relative regular files only,
    extensions it cannot decode are errors.
    Only triangle primitives (mode 4).  A malformed file raises
    ``meshbake.core.errors.InputError`` with a one-line message naming the file.
"""

from __future__ import annotations

import json
import os
import struct
from pathlib import Path

import numpy as np

from meshbake.core.atomic import write_bytes
from meshbake.core.errors import InputError

__all__ = ["encode_glb", "write_glb", "read_glb"]

_GLB_MAGIC, _CHUNK_JSON, _CHUNK_BIN = b"glTF", 0x4E4F534A, 0x004E4942
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_FLOAT, _U16, _U32 = 5126, 5123, 5125
_LINEAR, _LINEAR_MIPMAP_LINEAR, _REPEAT = 9729, 9987, 10497
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
# material texture slots, in image order; the pbrMetallicRoughness ones go there
_SLOTS = ("normalTexture", "occlusionTexture", "baseColorTexture", "metallicRoughnessTexture", "emissiveTexture")
_PBR_SLOTS = ("baseColorTexture", "metallicRoughnessTexture")


# ----------------------------------------------------------------------------- writing

def _array(a, ncols: int, what: str, n: int | None = None) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != ncols or (n is not None and len(a) != n):
        want = f"({n if n is not None else 'N'},{ncols})"
        raise ValueError(f"{what} must have shape {want}, got {a.shape}")
    return a


def _unit(v: np.ndarray, fallback) -> np.ndarray:
    """Unit vectors in float32; degenerate rows get ``fallback`` so the file stays valid."""
    n = np.linalg.norm(v, axis=1)
    ok = np.isfinite(n) & (n > 1e-12)
    out = np.where(ok[:, None], v / np.where(ok, n, 1.0)[:, None], np.asarray(fallback, float))
    return out.astype("<f4")


def encode_glb(positions, normals, uvs, tangents, faces, normal_texture_png=None, name="meshbake",
               textures=None, parts=None, material=None) -> bytes:
    if not np.isfinite(np.asarray(positions)).all():  # never write inf or NaN
        from meshbake.core.errors import MeshbakeError

        raise MeshbakeError("the mesh has non-finite vertex positions (is the scale too large?)")
    """Return a GLB (bytes) for one mesh; see the module docstring for the contract."""
    textures = dict(textures or {})
    node_parts = parts or [(name, None)]
    if normal_texture_png is not None:
        textures["normalTexture"] = normal_texture_png
    if set(textures) - set(_SLOTS):
        raise ValueError(f"unknown material texture slot(s): {sorted(set(textures) - set(_SLOTS))}")
    pos = _array(positions, 3, "positions")
    nv = len(pos)
    if nv == 0 or not np.isfinite(pos).all():
        raise ValueError("positions must be non-empty and finite")
    nrm = _unit(_array(normals, 3, "normals", nv), (0.0, 0.0, 1.0))
    uv = _array(uvs, 2, "uvs", nv)
    if not np.isfinite(uv).all():
        raise ValueError("uvs must be finite")
    tan = _array(tangents, 4, "tangents", nv)
    fc = np.asarray(faces)
    if fc.ndim != 2 or fc.shape[1] != 3 or len(fc) == 0 or not np.issubdtype(fc.dtype, np.integer):
        raise ValueError(f"faces must be a non-empty (F,3) integer array, got {fc.shape} {fc.dtype}")
    if fc.min() < 0 or fc.max() >= nv:
        raise ValueError(f"faces index outside 0..{nv - 1}")
    for slot, png in textures.items():
        if not bytes(png[:8]) == _PNG_SIGNATURE:
            raise ValueError(f"the {slot} is not PNG data")

    pos32 = pos.astype("<f4")
    # glTF puts the texcoord origin at the TOP-left of the image (t down); OBJ/trimesh v runs up.
    tex = np.column_stack([uv[:, 0], 1.0 - uv[:, 1]]).astype("<f4")
    # The handedness w stays as it is.  glTF defines the bitangent as B = w * cross(N, T) and
    # its normal maps are "+Y up": B must point toward the TOP of the image.  That is the +v
    # direction in the OBJ convention (= -t in glTF).  meshbake's tangents are computed with v
    # up, T = dP/du and B = dP/dv, so w already makes w * cross(N, T) point along +v, i.e.
    # toward the image top.  Flipping v -> 1 - v only relabels the texture coordinate; the
    # geometric direction B must take is unchanged, so negating w here would mirror the
    # green channel of every normal map.
    tan4 = np.empty((nv, 4), "<f4")
    tan4[:, :3] = _unit(tan[:, :3], (1.0, 0.0, 0.0))
    tan4[:, 3] = np.where(tan[:, 3] < 0, -1.0, 1.0)   # exactly +-1; 0 (and NaN) -> +1
    # uint16 suffices below 65536 vertices (max index V-1 <= 65534 also avoids the restart value).
    idx = fc.astype("<u2" if nv < 65536 else "<u4").reshape(-1)

    parts: list[bytes] = []
    views: list[dict] = []
    accessors: list[dict] = []
    offset = 0

    def add_view(data: bytes, target: int | None = None) -> int:
        nonlocal offset
        view = {"buffer": 0, "byteOffset": offset, "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        views.append(view)
        padded = data + b"\0" * (-len(data) % 4)   # keeps every view (and accessor) 4-byte aligned
        parts.append(padded)
        offset += len(padded)
        return len(views) - 1

    def add_accessor(arr: np.ndarray, ctype: int, kind: str, target: int, minmax=False) -> int:
        acc = {"bufferView": add_view(arr.tobytes(), target), "componentType": ctype,
               "count": len(arr), "type": kind}
        if minmax:   # float32 -> Python float is exact, so these equal the stored values bit for bit
            acc["min"], acc["max"] = arr.min(axis=0).tolist(), arr.max(axis=0).tolist()
        accessors.append(acc)
        return len(accessors) - 1

    attributes = {
        "POSITION": add_accessor(pos32, _FLOAT, "VEC3", _ARRAY_BUFFER, minmax=True),
        "NORMAL": add_accessor(nrm, _FLOAT, "VEC3", _ARRAY_BUFFER),
        "TEXCOORD_0": add_accessor(tex, _FLOAT, "VEC2", _ARRAY_BUFFER),
        "TANGENT": add_accessor(tan4, _FLOAT, "VEC4", _ARRAY_BUFFER),
    }
    # One mesh and node per named part, all sharing the vertex accessors (see the docstring).
    idx = idx.reshape(-1, 3)
    meshes, nodes = [], []
    for part_name, part_faces in node_parts:
        part_idx = idx if part_faces is None else idx[np.asarray(part_faces)]
        prim = {"attributes": dict(attributes), "material": 0, "mode": 4,
                "indices": add_accessor(part_idx.reshape(-1), _U16 if idx.dtype.itemsize == 2 else _U32,
                                        "SCALAR", _ELEMENT_ARRAY_BUFFER)}
        meshes.append({"name": part_name, "primitives": [prim]})
        nodes.append({"mesh": len(meshes) - 1, "name": part_name})
    extra = dict(material or {})
    material = {
        "name": name,
        "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1.0],
                                 "metallicFactor": 0.0, "roughnessFactor": 0.5},
    }
    doc = {
        "asset": {"version": "2.0", "generator": "meshbake"},
        "scene": 0,
        "scenes": [{"nodes": list(range(len(nodes)))}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": [material],
        "accessors": accessors,
        "bufferViews": views,
    }
    material.update(extra)
    if textures:
        _add_textures(doc, material, textures, add_view)
    doc["buffers"] = [{"byteLength": offset}]

    js = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    js += b" " * (-len(js) % 4)   # JSON chunk padding must be spaces
    bin_chunk = b"".join(parts)    # already zero-padded to 4 bytes
    total = 12 + 8 + len(js) + 8 + len(bin_chunk)
    return b"".join([struct.pack("<4sII", _GLB_MAGIC, 2, total),
                     struct.pack("<II", len(js), _CHUNK_JSON), js,
                     struct.pack("<II", len(bin_chunk), _CHUNK_BIN), bin_chunk])


def _add_textures(doc, material, textures, add_view) -> None:
    """Images, one sampler and textures for the slots, one image per distinct PNG; the material's references."""
    pngs, index = [], {}
    for slot in (slot for slot in _SLOTS if slot in textures):
        png = bytes(textures[slot])
        if png not in index:
            index[png] = len(pngs)
            pngs.append(png)
        ref = {"index": index[png]}
        if slot in _PBR_SLOTS:  # the baked texture is the value: factors 1
            pbr = material["pbrMetallicRoughness"]
            pbr[slot] = ref
            if slot == "baseColorTexture":
                pbr["baseColorFactor"] = [1.0, 1.0, 1.0, 1.0]
            else:
                pbr.update(metallicFactor=1.0, roughnessFactor=1.0)
        else:
            material[slot] = ref
        if slot == "emissiveTexture":
            material["emissiveFactor"] = [1.0, 1.0, 1.0]
    # No target: images are not GPU vertex/index buffers (the validator flags one if set).
    doc["images"] = [{"bufferView": add_view(png), "mimeType": "image/png"} for png in pngs]
    # Trilinear minification keeps a distant normal map from aliasing; repeat suits tiling UVs.
    doc["samplers"] = [{"magFilter": _LINEAR, "minFilter": _LINEAR_MIPMAP_LINEAR, "wrapS": _REPEAT, "wrapT": _REPEAT}]
    doc["textures"] = [{"sampler": 0, "source": i} for i in range(len(pngs))]


def write_glb(path: str | os.PathLike, positions, normals, uvs, tangents, faces,
              normal_texture_png=None, name="meshbake", textures=None, parts=None, material=None) -> Path:
    """Encode with ``encode_glb`` and write atomically; returns the path."""
    data = encode_glb(positions, normals, uvs, tangents, faces, normal_texture_png, name, textures, parts, material)
    return write_bytes(path, data)


# ----------------------------------------------------------------------------- reading
# The strict reader (meshbake.io.gltf_read) decodes documents, buffers and accessors, with its URI
# rules; this reader only picks what the preview needs from the first mesh.

def _attribute(acc, index) -> np.ndarray:
    """An accessor as this reader returns it: float32 for float and normalised data, ints as stored."""
    values = acc.get(index)
    return values.astype(np.float32) if values.dtype == np.float64 else values


def _parse(path: Path) -> dict:
    from .gltf_container import Accessors, check_extensions, read_buffers, read_document
    from .gltf_read import local_matrix

    doc, binary = read_document(path)
    check_extensions(doc)  # Draco / meshopt: a clear error, not zeros
    acc = Accessors(doc, read_buffers(path, doc, binary))
    if not doc.get("meshes"):
        raise ValueError("no meshes")
    prim = doc["meshes"][0]["primitives"][0]
    if prim.get("mode", 4) != 4:
        raise ValueError(f"primitive mode {prim['mode']} is not triangles")
    attrs = prim["attributes"]
    if "POSITION" not in attrs:
        raise ValueError("first primitive has no POSITION")
    out: dict = {k: _attribute(acc, attrs[k]) for k in ("POSITION", "NORMAL", "TEXCOORD_0", "TANGENT") if k in attrs}
    nv = len(out["POSITION"])
    idx = acc.get(prim["indices"]).reshape(-1).astype(np.int64) if "indices" in prim else np.arange(nv)
    # meshbake's parts: more meshes whose primitive shares the first one's attributes join it.
    more = [m["primitives"][0] for m in doc["meshes"][1:] if len(m.get("primitives", ())) == 1]
    more = [p for p in more if p.get("attributes") == attrs and "indices" in p and p.get("mode", 4) == 4]
    idx = np.concatenate([idx] + [acc.get(p["indices"]).reshape(-1).astype(np.int64) for p in more])
    if idx.size % 3 or (idx.size and (idx.min() < 0 or idx.max() >= nv)):
        raise ValueError("indices are not whole triangles within the vertex count")
    out["indices"] = idx.reshape(-1, 3)

    material = doc["materials"][prim["material"]] if "material" in prim else {}
    for slot, key in (("normalTexture", "normal_texture_png"), ("occlusionTexture", "occlusion_texture_png")):
        out[key] = _texture_bytes(path, doc, acc, material.get(slot))
    pbr = material.get("pbrMetallicRoughness") or {}
    out["base_color_texture_png"] = _texture_bytes(path, doc, acc, pbr.get("baseColorTexture"))
    out["metallic_roughness_texture_png"] = _texture_bytes(path, doc, acc, pbr.get("metallicRoughnessTexture"))
    out["emissive_texture_png"] = _texture_bytes(path, doc, acc, material.get("emissiveTexture"))

    nodes = doc.get("nodes", [])
    parent = {c: p for p, node in enumerate(nodes) for c in node.get("children", [])}
    holder = next((i for i, node in enumerate(nodes) if node.get("mesh") == 0), None)
    world, seen = np.eye(4), set()
    while holder is not None:   # walk up to the root: world = root @ ... @ holder
        if holder in seen:
            raise ValueError("node hierarchy has a cycle")
        seen.add(holder)
        world = local_matrix(nodes[holder]) @ world
        holder = parent.get(holder)
    out["node_matrix"] = world
    return out


def _texture_bytes(path: Path, doc, acc, ref):
    """The image bytes of a material texture reference, or None (images read as the strict reader does)."""
    from .gltf_materials import MaterialError, Materials

    if ref is None:
        return None
    source = doc["textures"][ref["index"]].get("source")   # absent for extension-only images
    if source is None:
        return None
    try:
        return Materials(path, doc, acc)._image(source, doc["images"][source]).read()
    except MaterialError as exc:
        raise ValueError(str(exc)) from None


def read_glb(path: str | os.PathLike) -> dict:
    """Read the first mesh primitive of a GLB; see the module docstring."""
    from meshbake.core.paths import regular_file

    from .gltf_container import GltfError

    path = regular_file(path, "glTF file")
    try:
        return _parse(path)
    except OSError as e:
        raise InputError(f"cannot read glTF file {path}: {e.strerror or e}") from e
    except (GltfError, KeyError, IndexError, ValueError, TypeError, AttributeError, struct.error) as e:
        detail = f"{type(e).__name__}: {e}" if isinstance(e, (KeyError, IndexError, TypeError)) else str(e)
        raise InputError(f"malformed glTF file {path}: {' '.join(detail.split())}") from e
