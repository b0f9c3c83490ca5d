"""Tests for meshbake.io.gltf: Khronos validation, round trip, trimesh interop, sample-file reading."""

from __future__ import annotations

import json
import shutil
import struct
import tempfile
import zlib
from pathlib import Path

import numpy as np
import pytest
import trimesh
from helpers import glb_bytes

from meshbake.core.errors import InputError
from meshbake.io.gltf import encode_glb, read_glb, write_glb

try:
    from tests.gltf_validator import ValidatorUnavailable, format_messages, validate
except ImportError:   # tests/ is not a package: pytest puts tests/ itself on sys.path
    from gltf_validator import ValidatorUnavailable, format_messages, validate

DATA = Path(__file__).parent / "data"
MIRROR_TEST = DATA / "NormalTangentMirrorTest.glb"


def _png(width=4, height=4, rgb=(128, 128, 255)) -> bytes:
    """A flat RGB PNG built with zlib only (a "straight up" tangent-space normal)."""
    def chunk(kind, body):
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))
    rows = b"".join(b"\0" + bytes(rgb) * width for _ in range(height))   # filter byte 0 per row
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b""))


def _plane(n=6):
    """A bumpy subdivided plane: non-unit normals, tangents at varied angles, w = +-1 mixed (and one 0)."""
    g = np.linspace(0.0, 1.0, n + 1)
    x, y = np.meshgrid(g, g)
    x, y = x.ravel(), y.ravel()
    z = 0.1 * np.sin(3 * x) * np.cos(2 * y)
    pos = np.column_stack([x, y, z])
    nrm = np.column_stack([-0.3 * np.cos(3 * x) * np.cos(2 * y), 0.2 * np.sin(3 * x) * np.sin(2 * y), np.ones_like(x)])
    nrm *= np.linspace(0.5, 3.0, len(x))[:, None]   # deliberately not unit length
    unit_n = nrm / np.linalg.norm(nrm, axis=1, keepdims=True)
    angle = np.linspace(0.0, 2 * np.pi, len(x), endpoint=False)
    ref = np.column_stack([np.cos(angle), np.sin(angle), np.zeros_like(x)])
    tan = ref - (ref * unit_n).sum(1, keepdims=True) * unit_n   # perpendicular to N
    w = np.where(np.arange(len(x)) % 3 == 0, -1.0, 1.0)
    w[1] = 0.0   # -> +1
    tangents = np.column_stack([tan * 2.0, w])
    uv = np.column_stack([x, y])   # OBJ convention, v up
    q = np.arange(n * (n + 1)).reshape(n, n + 1)[:, :n].ravel()
    faces = np.concatenate([np.column_stack([q, q + 1, q + n + 2]), np.column_stack([q, q + n + 2, q + n + 1])])
    return pos, nrm, uv, tangents, faces


@pytest.fixture(scope="module")
def plane_glb(tmp_path_factory):
    path = tmp_path_factory.mktemp("gltf") / "plane.glb"
    mesh = _plane()
    assert write_glb(path, *mesh, normal_texture_png=_png()) == path
    return path, mesh


def _unit(v):
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def read_glb_bytes(data: bytes) -> dict:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "m.glb"
        path.write_bytes(data)
        return read_glb(path)


def _glb_parts(data: bytes):
    js_len = struct.unpack_from("<I", data, 12)[0]
    return json.loads(data[20:20 + js_len]), data[28 + js_len:]


def test_khronos_validator_reports_no_errors(plane_glb):
    try:
        issues = validate(plane_glb[0])
    except ValidatorUnavailable as e:
        pytest.skip(str(e))
    assert issues["numErrors"] == 0, format_messages(issues)
    assert issues["numWarnings"] == 0, format_messages(issues)


def test_round_trip_and_file_layout(plane_glb):
    path, (pos, nrm, uv, tan, faces) = plane_glb
    got = read_glb(path)
    np.testing.assert_array_equal(got["POSITION"], pos.astype(np.float32))
    np.testing.assert_allclose(got["NORMAL"], _unit(nrm), atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(got["NORMAL"], axis=1), 1.0, atol=1e-6)
    # glTF's t runs down: the file stores (u, 1 - v).
    np.testing.assert_allclose(got["TEXCOORD_0"], np.column_stack([uv[:, 0], 1 - uv[:, 1]]), atol=1e-7)
    np.testing.assert_allclose(got["TANGENT"][:, :3], _unit(tan[:, :3]), atol=1e-6)
    np.testing.assert_array_equal(got["TANGENT"][:, 3], np.where(tan[:, 3] < 0, -1.0, 1.0))   # not flipped
    np.testing.assert_array_equal(got["indices"], faces)
    assert got["normal_texture_png"] == _png()
    np.testing.assert_array_equal(got["node_matrix"], np.eye(4))

    data = path.read_bytes()
    doc, _ = _glb_parts(data)
    assert len(data) % 4 == 0 and struct.unpack_from("<4sII", data) == (b"glTF", 2, len(data))
    assert doc["asset"]["generator"] == "meshbake"
    prim = doc["meshes"][0]["primitives"][0]
    acc = doc["accessors"]
    assert acc[prim["indices"]]["componentType"] == 5123   # uint16 below 65536 vertices
    position = acc[prim["attributes"]["POSITION"]]
    assert position["min"] == pos.astype(np.float32).min(0).tolist()
    assert position["max"] == pos.astype(np.float32).max(0).tolist()
    assert all(v["byteOffset"] % 4 == 0 for v in doc["bufferViews"])
    image_view = doc["images"][0]["bufferView"]
    assert "target" not in doc["bufferViews"][image_view]
    assert {v.get("target") for i, v in enumerate(doc["bufferViews"]) if i != image_view} == {34962, 34963}
    material = doc["materials"][0]
    assert material["pbrMetallicRoughness"]["metallicFactor"] == 0
    assert material["normalTexture"]["index"] == 0
    assert doc["samplers"][0]["wrapS"] == doc["samplers"][0]["wrapT"] == 10497


def test_trimesh_sees_same_mesh(plane_glb):
    path, (pos, nrm, uv, _, faces) = plane_glb
    scene = trimesh.load(path, process=False)
    meshes = list(scene.geometry.values()) if isinstance(scene, trimesh.Scene) else [scene]
    assert len(meshes) == 1
    mesh = meshes[0]
    np.testing.assert_allclose(mesh.vertices, pos, atol=1e-6)
    np.testing.assert_array_equal(mesh.faces, faces)
    np.testing.assert_allclose(mesh.visual.uv, uv, atol=1e-6)   # trimesh flips t back to v-up
    np.testing.assert_allclose(mesh.vertex_normals, _unit(nrm), atol=1e-5)


def test_handedness_matches_gltf_convention():
    """From the file alone: T follows +s and w*cross(N,T) points to the image top (-t), mirrored UVs too."""
    quad = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    pos = np.concatenate([quad, quad * [-1, 1, 1]])   # right quad, then its mirror image on the left
    uv = np.concatenate([quad[:, :2], quad[:, :2]])   # the left quad reuses the texture, mirrored
    # meshbake's tangents: T = dP/du, B = dP/dv (v up), w = sign(dot(cross(N, T), B)).
    tan = np.array([[1, 0, 0, 1]] * 4 + [[-1, 0, 0, -1]] * 4, float)
    faces = np.array([[0, 1, 2], [0, 2, 3], [4, 6, 5], [4, 7, 6]])
    got = read_glb_bytes(encode_glb(pos, np.tile([0, 0, 1.0], (8, 1)), uv, tan, faces))
    p, st, t4 = got["POSITION"].astype(float), got["TEXCOORD_0"].astype(float), got["TANGENT"].astype(float)
    n = got["NORMAL"].astype(float)
    for f in got["indices"]:
        dp = p[f[1:]] - p[f[0]]
        dst = st[f[1:]] - st[f[0]]
        dp_ds, dp_dt = np.linalg.solve(dst, dp)   # rows of dst^-1 @ dp: dP/ds and dP/dt
        t, w = t4[f[0], :3], t4[f[0], 3]
        assert t @ dp_ds > 0
        assert (w * np.cross(n[f[0]], t)) @ -dp_dt > 0


def test_uint32_indices_and_no_texture():
    nv = 65536
    pos = np.column_stack([np.arange(nv) % 256, np.arange(nv) // 256, np.zeros(nv)]).astype(float)
    faces = np.array([[0, 1, 256], [nv - 1, nv - 2, nv - 257]])
    data = encode_glb(pos, np.tile([0, 0, 1.0], (nv, 1)), pos[:, :2] / 256, np.tile([1, 0, 0, 1.0], (nv, 1)), faces)
    doc, _ = _glb_parts(data)
    assert doc["accessors"][doc["meshes"][0]["primitives"][0]["indices"]]["componentType"] == 5125
    assert "images" not in doc and "normalTexture" not in doc["materials"][0]
    got = read_glb_bytes(data)
    np.testing.assert_array_equal(got["indices"], faces)
    assert got["normal_texture_png"] is None


def test_encode_rejects_bad_input():
    pos, nrm, uv, tan, faces = _plane(2)
    with pytest.raises(ValueError):
        encode_glb(pos, nrm[:-1], uv, tan, faces)
    with pytest.raises(ValueError):
        encode_glb(pos, nrm, uv, tan, faces + len(pos))
    with pytest.raises(ValueError):
        encode_glb(pos, nrm, uv, tan, faces, normal_texture_png=b"not a png")


def _assemble(doc: dict, binary: bytes) -> bytes:
    return glb_bytes(doc, binary)


def test_reader_interleaved_normalized_unindexed_hierarchy(tmp_path):
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [2, 1, 0], [1, 2, 0]], "<f4")
    uv16 = np.array([[0, 0], [65535, 0], [0, 65535], [32768, 1], [7, 9], [65535, 65535]], "<u2")
    nrm8 = np.array([[0, 0, 127], [0, 0, -128], [127, 0, 0], [0, -127, 0], [64, 0, 0], [0, 0, 127]], "<i1")
    inter = np.zeros(6, dtype=[("p", "<f4", 3), ("uv", "<u2", 2)])   # stride 16: POSITION + TEXCOORD_0
    inter["p"], inter["uv"] = pos, uv16
    binary = b"\xAA" * 8 + inter.tobytes() + nrm8.tobytes()
    doc = {
        "asset": {"version": "2.0"},
        "buffers": [{"byteLength": len(binary)}],
        "bufferViews": [{"buffer": 0, "byteOffset": 8, "byteLength": 96, "byteStride": 16},
                        {"buffer": 0, "byteOffset": 104, "byteLength": 18}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 6, "type": "VEC3"},
                      {"bufferView": 0, "byteOffset": 12, "componentType": 5123, "normalized": True,
                       "count": 6, "type": "VEC2"},
                      {"bufferView": 1, "componentType": 5120, "normalized": True, "count": 6, "type": "VEC3"}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1, "NORMAL": 2}}]}],
        "nodes": [{"children": [1], "translation": [1, 2, 3], "rotation": [0, 0, np.sqrt(0.5), np.sqrt(0.5)],
                   "scale": [2, 2, 2]},
                  {"children": [2], "matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 5, 0, 0, 1]},
                  {"mesh": 0}],
        "scenes": [{"nodes": [0]}],
    }
    path = tmp_path / "hand.glb"
    path.write_bytes(_assemble(doc, binary))
    got = read_glb(path)
    np.testing.assert_array_equal(got["POSITION"], pos)
    np.testing.assert_allclose(got["TEXCOORD_0"], uv16 / 65535.0, rtol=1e-6)
    np.testing.assert_allclose(got["NORMAL"], np.maximum(nrm8 / 127.0, -1.0), rtol=1e-6)
    np.testing.assert_array_equal(got["indices"], [[0, 1, 2], [3, 4, 5]])   # no indices -> sequential
    assert "TANGENT" not in got and got["normal_texture_png"] is None
    # root: T(1,2,3) @ Rz(90) @ S(2); child: translate x by 5 -> world x offset 5 becomes (0, 10, 0).
    expected = np.array([[0, -2, 0, 1], [2, 0, 0, 12], [0, 0, 2, 3], [0, 0, 0, 1]], float)
    np.testing.assert_allclose(got["node_matrix"], expected, atol=1e-12)


@pytest.mark.parametrize("corrupt", [
    lambda d: d[:100],                                    # truncated
    lambda d: b"GLTF" + d[4:],                            # bad magic
    lambda d: d[:20] + b"{not json" + d[29:],             # broken JSON chunk
    lambda d: _drop_bin(d),                               # BIN chunk shorter than the buffer
])
def test_malformed_files_raise_input_error(plane_glb, tmp_path, corrupt):
    bad = tmp_path / "bad.glb"
    bad.write_bytes(corrupt(plane_glb[0].read_bytes()))
    with pytest.raises(InputError) as e:
        read_glb(bad)
    msg = str(e.value)
    assert str(bad) in msg and "\n" not in msg


def _drop_bin(data: bytes) -> bytes:
    doc, binary = _glb_parts(data)
    return _assemble(doc, binary[:64])


def test_missing_file_raises_input_error(tmp_path):
    with pytest.raises(InputError, match="nope.glb"):
        read_glb(tmp_path / "nope.glb")


def test_read_normal_tangent_mirror_sample(tmp_path):
    path = tmp_path / MIRROR_TEST.name
    shutil.copy(MIRROR_TEST, path)   # read a copy, so nothing can touch the checked-in file
    got = read_glb(path)
    tan = got["TANGENT"]
    assert set(np.unique(tan[:, 3])) == {-1.0, 1.0}
    np.testing.assert_allclose(np.linalg.norm(tan[:, :3], axis=1), 1.0, atol=1e-3)
    assert len(got["POSITION"]) == len(got["NORMAL"]) == len(got["TEXCOORD_0"]) == len(tan)
    assert got["normal_texture_png"][:8] == b"\x89PNG\r\n\x1a\n"
    np.testing.assert_array_equal(got["node_matrix"], np.eye(4))

    mesh = trimesh.load(path, process=False, force="mesh")
    assert len(mesh.vertices) == len(got["POSITION"]) and len(mesh.faces) == len(got["indices"])
    np.testing.assert_allclose(mesh.vertices, got["POSITION"], atol=1e-6)
    np.testing.assert_array_equal(mesh.faces, got["indices"])
    np.testing.assert_allclose(mesh.visual.uv[:, 1], 1.0 - got["TEXCOORD_0"][:, 1], atol=1e-6)


def test_mirror_sample_matches_pygltflib(tmp_path):
    pygltflib = pytest.importorskip("pygltflib")
    gltf = pygltflib.GLTF2().load(str(MIRROR_TEST))
    blob = gltf.binary_blob()
    prim = gltf.meshes[0].primitives[0]
    got = read_glb(MIRROR_TEST)

    def accessor(i, dtype, ncomp):
        acc = gltf.accessors[i]
        view = gltf.bufferViews[acc.bufferView]
        start = (view.byteOffset or 0) + (acc.byteOffset or 0)
        return np.frombuffer(blob, dtype, acc.count * ncomp, start).reshape(acc.count, ncomp)

    np.testing.assert_array_equal(got["TANGENT"], accessor(prim.attributes.TANGENT, "<f4", 4))
    np.testing.assert_array_equal(got["POSITION"], accessor(prim.attributes.POSITION, "<f4", 3))
    np.testing.assert_array_equal(got["indices"].ravel(), accessor(prim.indices, "<u2", 1).ravel())
