"""The glTF 2.0 container, strictly: the document, its buffers and its accessors as numpy arrays.

Contract (the layer under :mod:`meshbake.io.gltf_read`, which reads geometry, and of
:mod:`meshbake.io.gltf`'s checks of what it writes)
- ``read_document(path) -> (gltf dict, GLB BIN chunk or None)``: a .gltf's JSON or a GLB's chunks.
- ``read_buffers(path, gltf, binary)``: every buffer as a memoryview of exactly its
  ``byteLength``: the BIN chunk, a ``data:`` URI or a regular file beside the document
  (``buffer_uri``: never an absolute, remote or escaping path).
- ``Accessors(gltf, buffers).get(i)``: accessor ``i`` as an (count, width) array, decoded as
  the specification says: every component type, ``normalized`` integers (float64),
  ``byteStride`` and **sparse** substitution; floats come back as float64.
- ``check_extensions(gltf)``: a required extension that changes how geometry is stored (Draco,
  meshopt, ...) is an error; material, texture and light ones are left to their readers.
- Errors are ``GltfError`` (what is wrong; the reader adds the file name). Nothing is
  allocated from a declared size before that size is checked against the bytes present.
"""

from __future__ import annotations

import base64
import json
import struct
from pathlib import Path

import numpy as np

from meshbake.core.errors import InputError
from meshbake.core.paths import regular_file, uri_file

_COMPONENT = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
# Required extensions that do not change geometry (materials, textures, lights) or that plain
# accessor decoding already handles (quantization). The material and texture ones meshbake does not
# implement are errors later, for the maps that read materials (gltf_materials.required_errors).
_HARMLESS_PREFIXES = ("KHR_materials_", "KHR_texture_", "EXT_texture_", "KHR_lights_", "KHR_mesh_quantization",
                      "KHR_xmp", "KHR_animation_pointer")
_GLB_MAGIC, _JSON, _BIN = 0x46546C67, 0x4E4F534A, 0x004E4942


class GltfError(Exception):
    """Internal: what is wrong; read_gltf adds the file name."""


def _split_glb(data: bytes):
    if len(data) < 20:
        raise GltfError("truncated GLB header")
    magic, version, length = struct.unpack_from("<III", data, 0)
    if magic != _GLB_MAGIC or version != 2:
        raise GltfError("not a glTF 2.0 binary (bad GLB header)")
    if length > len(data):
        raise GltfError(f"truncated GLB (header says {length} bytes, file has {len(data)})")
    pos, doc, binary = 12, None, None
    while pos + 8 <= length:
        size, kind = struct.unpack_from("<II", data, pos)
        body = data[pos + 8:pos + 8 + size]
        if len(body) < size:
            raise GltfError("truncated GLB chunk")
        if kind == _JSON and doc is None:
            doc = body
        elif kind == _BIN and binary is None:
            binary = body
        pos += 8 + size + (-size % 4)
    if doc is None:
        raise GltfError("GLB has no JSON chunk")
    return doc, binary


def read_document(path: Path):
    data = path.read_bytes()
    doc, binary = _split_glb(data) if data[:4] == b"glTF" else (data, None)
    try:
        gltf = json.loads(doc.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise GltfError(f"not valid glTF JSON ({exc})") from None
    if not isinstance(gltf, dict) or not str(gltf.get("asset", {}).get("version", "")).startswith("2"):
        raise GltfError("not a glTF 2.0 document (asset.version must be 2.x)")
    return gltf, binary


def buffer_uri(path: Path, uri: str) -> Path:
    file = uri_file(path.parent, uri)
    if file is None:
        raise GltfError(f"buffer URI {uri[:80]!r} is not a relative file path (only files beside the glTF are read)")
    return file


def listed(gltf, key):
    items = gltf.get(key, [])
    if not isinstance(items, list) or not all(isinstance(x, dict) for x in items):
        raise GltfError(f"'{key}' must be a list of objects")
    return items


def read_buffers(path: Path, gltf, binary) -> list:
    out = []
    for i, b in enumerate(listed(gltf, "buffers")):
        uri, length = b.get("uri"), int(b.get("byteLength", 0))
        if uri is None:
            if binary is None or i != 0:
                raise GltfError(f"buffer {i} has no URI and no GLB BIN chunk")
            data = binary
        elif uri.startswith("data:"):
            try:
                data = base64.b64decode(uri.split(",", 1)[1], validate=False)
            except (IndexError, ValueError):
                raise GltfError(f"buffer {i}: malformed data URI") from None
        else:
            file = buffer_uri(path, uri)
            try:
                data = regular_file(file, "buffer file").read_bytes()
            except InputError as exc:
                raise GltfError(f"buffer {i}: {exc}") from None
        if len(data) < length:
            raise GltfError(f"buffer {i} is truncated ({len(data)} of {length} bytes)")
        out.append(memoryview(data)[:length] if length else memoryview(data))
    return out


def check_extensions(gltf) -> None:
    for ext in gltf.get("extensionsRequired", []) or []:
        if not str(ext).startswith(_HARMLESS_PREFIXES):
            raise GltfError(f"uses the required extension {ext}, which meshbake cannot decode "
                       "(export the mesh without compression)")


class Accessors:
    def __init__(self, gltf, buffers):
        self.gltf, self.buffers = gltf, buffers
        self.views, self.items = listed(gltf, "bufferViews"), listed(gltf, "accessors")

    def _view(self, index):
        if not isinstance(index, int) or not 0 <= index < len(self.views):
            raise GltfError(f"buffer view {index!r} does not exist")
        v = self.views[index]
        if "EXT_meshopt_compression" in (v.get("extensions") or {}):
            raise GltfError("uses EXT_meshopt_compression, which meshbake cannot decode "
                       "(export the mesh without compression)")
        b = v.get("buffer")
        if not isinstance(b, int) or not 0 <= b < len(self.buffers):
            raise GltfError(f"buffer view {index} names a missing buffer")
        start, length = int(v.get("byteOffset", 0)), int(v.get("byteLength", 0))
        if start < 0 or length < 0 or start + length > len(self.buffers[b]):
            raise GltfError(f"buffer view {index} reads past the end of buffer {b}")
        return self.buffers[b][start:start + length], int(v.get("byteStride", 0) or 0)

    def _read(self, view_index, offset, count, dtype, width, stride=None):
        view, view_stride = self._view(view_index)
        item = np.dtype(dtype).itemsize * width
        stride = stride if stride is not None else (view_stride or item)
        if count < 0 or offset < 0 or stride < item:
            raise GltfError("accessor with a negative count or offset, or a stride smaller than its element")
        if count and offset + stride * (count - 1) + item > len(view):
            raise GltfError(f"accessor reads past its buffer view ({count} elements)")
        if count == 0:
            return np.zeros((0, width), dtype)
        raw = np.frombuffer(view, np.uint8, stride * (count - 1) + item, offset)
        rows = np.lib.stride_tricks.as_strided(raw, (count, item), (stride, 1))
        return np.ascontiguousarray(rows).view(dtype).reshape(count, width)

    def get(self, index) -> np.ndarray:
        if not isinstance(index, int) or not 0 <= index < len(self.items):
            raise GltfError(f"accessor {index!r} does not exist")
        a = self.items[index]
        dtype, width = _COMPONENT.get(a.get("componentType")), _WIDTH.get(a.get("type"))
        count = a.get("count")
        if dtype is None or width is None or not isinstance(count, int):
            raise GltfError(f"accessor {index} has an unknown component type, type or count")
        if "bufferView" in a:
            values = self._read(a["bufferView"], int(a.get("byteOffset", 0)), count, dtype, width)
        else:
            values = np.zeros((count, width), dtype) if 0 <= count <= 1 << 24 else None
            if values is None:
                raise GltfError(f"accessor {index} declares {count} elements without data")
        if "sparse" in a:
            values = self._sparse(values.copy(), a["sparse"], dtype, width, index)
        if a.get("normalized") and dtype != np.float32:
            values = _unnormalise(values, dtype)
        return values.astype(np.float64) if dtype == np.float32 or a.get("normalized") else values

    def _sparse(self, values, sparse, dtype, width, index):
        n = sparse.get("count", 0)
        ind, val = sparse.get("indices", {}), sparse.get("values", {})
        idt = _COMPONENT.get(ind.get("componentType"))
        if not isinstance(n, int) or n < 1 or idt not in (np.uint8, np.uint16, np.uint32):
            raise GltfError(f"accessor {index} has a malformed sparse block")
        at = self._read(ind.get("bufferView"), int(ind.get("byteOffset", 0)), n, idt, 1, np.dtype(idt).itemsize)
        new = self._read(val.get("bufferView"), int(val.get("byteOffset", 0)), n, dtype, width,
                         np.dtype(dtype).itemsize * width)
        at = at[:, 0].astype(np.int64)
        if at.size and (at.min() < 0 or at.max() >= len(values)):
            raise GltfError(f"accessor {index}: sparse indices out of range")
        values[at] = new
        return values


def _unnormalise(values, dtype):
    info = np.iinfo(dtype)
    out = values.astype(np.float64) / info.max
    return np.maximum(out, -1.0) if info.min < 0 else out
