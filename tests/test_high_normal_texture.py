"""The high's normal texture in the normal maps, and the files' own tangents (issue 19).

Truth the code did not make: a flat high whose whole relief is a normal texture made here from an
analytic height field h(x, y) (object space), encoded in the tangent frame the texture's UVs give
(T = unit dP/du', B = w N x T, worked out from the affine UV map by hand), with a rotated and scaled
UV set (TEXCOORD_1 through KHR_texture_transform). Baked onto a flat low with other UVs, the
tangent-space map decoded through the low's (analytic) MikkTSpace frame is the analytic normal.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from analytic import grid_faces, texel_uv
from helpers import glb_bytes

import meshbake
from meshbake.core.errors import InputError
from meshbake.io.png import encode_png

SIZE = 64
TEX = 256
ROT, SCALE = 0.5, (0.6, 0.75)  # the high's UVs: uv1 = 0.5 + R(ROT) S (xy - 0.5) (meshbake's v up)
KHR = {"offset": [-0.048, 0.255], "rotation": 0.3, "scale": [0.9, 0.8]}  # on top, through the extension
A, K = 0.02, 2.0  # h = A (sin(2 pi K x) + cos(2 pi K y) + sin(2 pi K (x + y) / 2))


def grad_h(x, y):
    w = 2 * np.pi * K
    return (A * w * (np.cos(w * x) + 0.5 * np.cos(w * (x + y) / 2)),
            A * w * (-np.sin(w * y) + 0.5 * np.cos(w * (x + y) / 2)))


def true_normal(x, y):
    hx, hy = grad_h(x, y)
    n = np.stack([-hx, -hy, np.ones_like(hx)], axis=-1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def rot(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s], [s, c]])


def khr_meshbake():
    """KHR_texture_transform as an affine map of meshbake (u, v up) UVs, from the extension's text:
    glTF st' = offset + Rg S st with Rg rows [[c, s], [-s, c]], and v = 1 - t."""
    c, s = np.cos(KHR["rotation"]), np.sin(KHR["rotation"])
    rg, sc, off = np.array([[c, s], [-s, c]]), np.diag(KHR["scale"]), np.array(KHR["offset"])
    f = np.diag([1.0, -1.0])  # st = f uv + (0, 1)
    m = f @ rg @ sc @ f
    b = f @ (rg @ sc @ np.array([0.0, 1.0]) + off) + np.array([0.0, 1.0])
    return m, b


def uv_map():
    """(M, b): the texture coordinate of object (x, y) is M (x, y) + b (UV set then the transform)."""
    m1 = rot(ROT) @ np.diag(SCALE)
    b1 = 0.5 - m1 @ np.array([0.5, 0.5])
    m2, b2 = khr_meshbake()
    return m2 @ m1, m2 @ b1 + b2


def tangent_frame(m):
    """Analytic frame of the texture on the plane z = 0: T = unit dP/du', w, B = w N x T."""
    dp = np.linalg.inv(m)  # columns: dP/du', dP/dv'
    t = np.append(dp[:, 0] / np.linalg.norm(dp[:, 0]), 0.0)
    w = 1.0 if np.linalg.det(m) > 0 else -1.0
    return t, w, w * np.cross([0.0, 0.0, 1.0], t)


def normal_png(t=None, w=None):
    """The normal texture: per texel, the analytic normal at its object point in frame (t, w)."""
    m, b = uv_map()
    t0, w0, _ = tangent_frame(m)
    t, w = (t0, w0) if t is None else (t, w)
    bt = w * np.cross([0.0, 0.0, 1.0], t)
    u, v = texel_uv(TEX, TEX)
    xy = np.linalg.solve(m, np.stack([u.ravel() - b[0], v.ravel() - b[1]]))
    n = true_normal(xy[0], xy[1]).reshape(TEX, TEX, 3)
    ts = np.stack([n @ t, n @ bt, n[..., 2]], axis=-1)
    return encode_png(ts * 0.5 + 0.5, bit_depth=16)


class Glb:
    """A GLB written by hand (json + struct + numpy)."""

    def __init__(self):
        self.blob = bytearray()
        self.doc = {"asset": {"version": "2.0"}, "accessors": [], "bufferViews": [], "meshes": [], "nodes": [],
                    "materials": [], "textures": [], "images": [], "samplers": [{"wrapS": 33071, "wrapT": 33071}]}

    def _view(self, data):
        self.blob += b"\0" * (-len(self.blob) % 4)
        self.doc["bufferViews"].append({"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)})
        self.blob += data
        return len(self.doc["bufferViews"]) - 1

    def accessor(self, array, kind, ctype=5126):
        a = np.ascontiguousarray(array, dtype=np.uint32 if ctype == 5125 else np.float32)
        acc = {"bufferView": self._view(a.tobytes()), "componentType": ctype, "count": len(a), "type": kind}
        if kind == "VEC3" and ctype == 5126:
            acc.update(min=a.min(axis=0).tolist(), max=a.max(axis=0).tolist())
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def texture(self, png):
        self.doc["images"].append({"bufferView": self._view(png), "mimeType": "image/png"})
        self.doc["textures"].append({"source": len(self.doc["images"]) - 1, "sampler": 0})
        return len(self.doc["textures"]) - 1

    def mesh(self, vertices, faces, material=None, **attrs):
        kinds = {2: "VEC2", 3: "VEC3", 4: "VEC4"}
        a = {"POSITION": self.accessor(vertices, "VEC3")}
        a.update({k: self.accessor(v, kinds[np.shape(v)[1]]) for k, v in attrs.items()})
        prim = {"attributes": a, "indices": self.accessor(np.asarray(faces).reshape(-1), "SCALAR", 5125)}
        if material is not None:
            prim["material"] = material
        self.doc["meshes"].append({"primitives": [prim]})
        self.doc["nodes"].append({"mesh": len(self.doc["meshes"]) - 1})

    def write(self, path):
        doc = dict(self.doc, scenes=[{"nodes": list(range(len(self.doc["nodes"])))}], scene=0,
                   buffers=[{"byteLength": len(self.blob)}])
        doc = {k: v for k, v in doc.items() if v != []}
        if any("KHR_texture_transform" in json.dumps(m) for m in doc.get("materials", [])):
            doc["extensionsUsed"] = ["KHR_texture_transform"]
        path.write_bytes(glb_bytes(doc, self.blob))
        return path


def plane(n=9, z=0.0):
    t = np.linspace(0, 1, n)
    X, Y = np.meshgrid(t, t)
    return np.column_stack([X.ravel(), Y.ravel(), np.full(n * n, z)]), grid_faces(n)


def st(uv):
    return np.column_stack([uv[:, 0], 1 - uv[:, 1]])


def high_glb(path, png=None, tangent=None, info=None, garbage=False, texcoord=1):
    v, f = plane()
    m1 = rot(ROT) @ np.diag(SCALE)
    uv1 = (v[:, :2] - 0.5) @ m1.T + 0.5
    g = Glb()
    tex = g.texture(b"not an image at all" if garbage else (png or normal_png()))
    ref = {"index": tex, "texCoord": texcoord, "extensions": {"KHR_texture_transform": KHR}} if info is None else \
        {"index": tex, **info}
    g.doc["materials"].append({"name": "relief", "normalTexture": ref})
    attrs = {"NORMAL": np.tile([0.0, 0.0, 1.0], (len(v), 1)), "TEXCOORD_0": st(v[:, :2]), "TEXCOORD_1": st(uv1)}
    if tangent is not None:
        attrs["TANGENT"] = np.tile(tangent, (len(v), 1))
    g.mesh(v, f, 0, **attrs)
    return g.write(path)


def low_plane():
    """The low: the plane at z = 0.01 with UVs (1 - y, x): MikkTSpace T = -y, w = +1 (B = +x), by hand."""
    v, f = plane(3, 0.01)
    uv = np.column_stack([1 - v[:, 1], v[:, 0]])
    return trimesh.Trimesh(v, f, vertex_normals=np.tile([0.0, 0.0, 1.0], (len(v), 1)), process=False,
                           visual=trimesh.visual.TextureVisuals(uv=uv))


LOW_T, LOW_W = np.array([0.0, -1.0, 0.0]), 1.0


def decode(ts, t, w, n=(0.0, 0.0, 1.0)):
    n = np.asarray(n, float)
    out = ts[..., :1] * t + ts[..., 1:2] * (w * np.cross(n, t)) + ts[..., 2:3] * n
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def truth_on_low(size=SIZE):
    u, v = texel_uv(size, size)
    x, y = v, 1 - u  # low UVs (1 - y, x)
    return true_normal(x, y)


def angles(a, b, border=3):
    d = np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1, 1)))
    return d[border:d.shape[0] - border, border:d.shape[1] - border]


def bake(high, low=None, **kw):
    kw = {"size": SIZE, "samples": 1, "padding": 0, "bit_depth": 16, "ray_distance": 0.05, **kw}
    return meshbake.bake(high, low_plane() if low is None else low, **kw)


def test_the_high_normal_texture_gives_the_analytic_normal(tmp_path):
    r = bake(high_glb(tmp_path / "high.glb"), maps="normal,object-normal")
    assert r.report["high_normal_texture"] == "used"
    assert np.allclose(r.tangents[:, :3], LOW_T, atol=1e-6) and np.all(r.tangents[:, 3] == LOW_W)
    truth = truth_on_low()
    d = angles(decode(r.maps["normal"], LOW_T, LOW_W), truth)
    print(f"tangent-space: mean {d.mean():.3f} deg, p99 {np.percentile(d, 99):.3f} deg")
    assert d.mean() < 0.4 and np.percentile(d, 99) < 1.0
    d = angles(r.maps["object_normal"], truth)
    assert d.mean() < 0.4 and np.percentile(d, 99) < 1.0
    assert angles(truth, np.array([0.0, 0.0, 1.0])).mean() > 5  # the relief is there to find


def test_ignore_bakes_the_flat_geometry(tmp_path):
    r = bake(high_glb(tmp_path / "high.glb"), maps="normal", high_normal_texture="ignore")
    assert r.report["high_normal_texture"] == "ignored"
    assert angles(r.maps["normal"], np.array([0.0, 0.0, 1.0]), 0).max() < 0.01


def test_a_high_without_a_normal_texture_reports_none(tmp_path):
    v, f = plane()
    g = Glb()
    g.mesh(v, f, NORMAL=np.tile([0.0, 0.0, 1.0], (len(v), 1)), TEXCOORD_0=st(v[:, :2]))
    assert bake(g.write(tmp_path / "h.glb"), maps="normal").report["high_normal_texture"] == "none"


def test_the_highs_tangent_is_used_and_agrees_with_mikktspace(tmp_path):
    t, w, _ = tangent_frame(uv_map()[0])
    plain = bake(high_glb(tmp_path / "a.glb"), maps="normal").maps["normal"]
    same = bake(high_glb(tmp_path / "b.glb", tangent=[*t, w]), maps="normal").maps["normal"]
    assert angles(plain, same, 0).max() < 0.05
    # A TANGENT that is not MikkTSpace's (turned 90 degrees, mirrored): the texture encoded in that frame.
    other = np.array([-t[1], t[0], 0.0])
    png = normal_png(other, -w)
    r = bake(high_glb(tmp_path / "c.glb", png=png, tangent=[*other, -w]), maps="normal")
    d = angles(decode(r.maps["normal"], LOW_T, LOW_W), truth_on_low())
    assert d.mean() < 0.4 and np.percentile(d, 99) < 1.0
    wrong = bake(high_glb(tmp_path / "d.glb", png=png), maps="normal")  # no TANGENT: MikkTSpace, wrong frame
    assert angles(decode(wrong.maps["normal"], LOW_T, LOW_W), truth_on_low()).mean() > 3


def test_bent_normal_on_an_open_plane_is_the_perturbed_normal(tmp_path):
    r = bake(high_glb(tmp_path / "high.glb"), maps="normal,bent-normal", ao_rays=16, size=32)
    d = angles(r.maps["bent_normal"], r.maps["normal"], 2)
    assert d.mean() < 0.5


def low_glb(path, tangent):
    low = low_plane()
    g = Glb()
    g.mesh(low.vertices, low.faces, NORMAL=low.vertex_normals, TEXCOORD_0=st(low.visual.uv),
           TANGENT=np.tile(tangent, (len(low.vertices), 1)))
    return g.write(path)


def test_tangents_file_bakes_in_and_writes_the_lows_own_tangent(tmp_path):
    from helpers import assert_valid_gltf

    from meshbake.io.gltf import read_glb

    c, s = np.cos(0.5), np.sin(0.5)
    own = np.array([-s, -c, 0.0, 1.0])  # LOW_T turned 30 degrees in the plane: not MikkTSpace's
    low = low_glb(tmp_path / "low.glb", own)
    r = bake(high_glb(tmp_path / "high.glb"), low, maps="normal", tangents="file")
    assert np.allclose(r.tangents, own, atol=1e-6)
    d = angles(decode(r.maps["normal"], own[:3], own[3]), truth_on_low())
    assert d.mean() < 0.4 and np.percentile(d, 99) < 1.0
    assert r.report["low"]["tangents_replaced"] is False
    files = r.save(tmp_path / "out", "low")
    assert np.allclose(read_glb(files["glb"])["TANGENT"], own, atol=1e-6)
    assert_valid_gltf(files["glb"])
    default = bake(high_glb(tmp_path / "high.glb"), low, maps="normal")
    assert default.report["low"]["tangents_replaced"] is True and default.report["low"]["tangents_differ"] == 9
    assert any("its TANGENT was replaced by MikkTSpace tangents" in w and "--tangents file keeps it" in w
               for w in default.report["warnings"])


def test_tangents_file_without_a_tangent_names_the_file(tmp_path):
    with pytest.raises(InputError, match=r"low\.glb: has no TANGENT"):
        v, f = plane(3)
        g = Glb()
        g.mesh(v, f, TEXCOORD_0=st(v[:, :2]))
        bake(high_glb(tmp_path / "high.glb"), g.write(tmp_path / "low.glb"), maps="normal", tangents="file")


def test_a_normal_texture_that_cannot_be_decoded(tmp_path):
    high = high_glb(tmp_path / "high.glb", garbage=True)
    with pytest.raises(InputError) as e:
        bake(high, maps="normal")
    msg = str(e.value)
    assert "\n" not in msg and "'relief'" in msg and "normalTexture" in msg and "high.glb" in msg
    assert "height" in bake(high, maps="height").maps  # a map that does not read it still bakes


def test_a_normal_texture_whose_size_is_not_what_it_claims(tmp_path):
    """Its PNG header says twice the width its pixel data holds: one line naming the file, the material and
    the slot, for the maps that read it only."""
    import struct
    import zlib

    png = normal_png()
    at = png.index(b"IHDR")  # length (4 bytes) sits before the type; data 13 bytes; CRC after
    width, height = struct.unpack(">II", png[at + 4:at + 12])
    data = struct.pack(">II", 2 * width, height) + png[at + 12:at + 17]
    lying = png[:at + 4] + data + struct.pack(">I", zlib.crc32(b"IHDR" + data)) + png[at + 21:]
    high = high_glb(tmp_path / "high.glb", png=lying)
    with pytest.raises(InputError) as e:
        bake(high, maps="normal")
    msg = str(e.value)
    assert "\n" not in msg and "'relief'" in msg and "normalTexture" in msg and "high.glb" in msg, msg
    assert "height" in bake(high, maps="height").maps


def test_a_texcoord_the_primitive_lacks(tmp_path):
    high = high_glb(tmp_path / "high.glb", info={"texCoord": 2})
    with pytest.raises(InputError, match=r"high\.glb: material 'relief': normalTexture reads TEXCOORD_2"):
        bake(high, maps="object-normal")
    assert bake(high, maps="normal", high_normal_texture="ignore").report["high_normal_texture"] == "ignored"


def write_obj_plane(path, mtl_lines, png):
    v, f = plane()
    m = rot(ROT) @ np.diag(SCALE)
    uv = (v[:, :2] - 0.5) @ m.T + 0.5
    (path.parent / "n.png").write_bytes(png)
    (path.parent / "m.mtl").write_text("newmtl relief\n" + "\n".join(mtl_lines) + "\n")
    lines = ["mtllib m.mtl", "usemtl relief"] + [f"v {a} {b} {c}" for a, b, c in v]
    lines += [f"vt {a} {b}" for a, b in uv] + ["vn 0 0 1"]
    lines += [f"f {a + 1}/{a + 1}/1 {b + 1}/{b + 1}/1 {c + 1}/{c + 1}/1" for a, b, c in f]
    path.write_text("\n".join(lines) + "\n")
    return path


def obj_png():
    """The normal texture for the OBJ's UVs (no KHR transform): its frame from that UV map alone."""
    global KHR
    saved, KHR = KHR, {"offset": [0.0, 0.0], "rotation": 0.0, "scale": [1.0, 1.0]}
    try:
        return normal_png()
    finally:
        KHR = saved


@pytest.mark.parametrize("key", ["norm", "map_Bump", "bump"])
def test_an_mtl_normal_texture(tmp_path, key):
    r = bake(write_obj_plane(tmp_path / "high.obj", [f"{key} n.png"], obj_png()), maps="normal")
    assert r.report["high_normal_texture"] == "used"
    d = angles(decode(r.maps["normal"], LOW_T, LOW_W), truth_on_low())
    assert d.mean() < 0.4 and np.percentile(d, 99) < 1.0


def test_an_mtl_height_bump_map_is_not_a_normal_texture(tmp_path):
    gray = encode_png(np.full((8, 8), 0.5), bit_depth=8)
    r = bake(write_obj_plane(tmp_path / "high.obj", ["map_Bump -bm 2 n.png"], gray), maps="normal")
    assert r.report["high_normal_texture"] == "none"
    assert any("'relief'" in w and "not a normal map" in w for w in r.report["warnings"])


def test_a_real_asset_baked_onto_itself_gives_back_its_normal_texture():
    """Khronos NormalTangentMirrorTest (TANGENT, mirrored UVs, a 2048^2 normal texture) onto itself in its
    own tangents: each texel is the texture at its centre (at 128^2 the mean of the 2 x 2 texels there)."""
    from pathlib import Path

    from scipy.ndimage import binary_erosion

    from meshbake.io.load import load_mesh
    from meshbake.io.png_read import read_png_bytes
    from meshbake.io.surface import surface_of

    path = Path(__file__).parent / "data" / "NormalTangentMirrorTest.glb"
    r = meshbake.bake(path, path, size=128, samples=1, maps="normal", tangents="file", padding=0, bit_depth=16)
    assert r.report["high_normal_texture"] == "used" and r.report["low"]["tangents_replaced"] is False
    img = read_png_bytes(surface_of(load_mesh(path)).materials[0].normal_texture.source.read())[0][..., :3]
    k = len(img) // 128
    h = k // 2
    v = sum(img[y::k, x::k] for y in (h - 1, h) for x in (h - 1, h)) / 2 - 1  # 2 * mean - 1
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    inner = binary_erosion(r.valid, iterations=2)
    d = np.degrees(np.arccos(np.clip(np.sum(r.maps["normal"] * v, axis=-1), -1, 1)))[inner]
    assert inner.sum() > 2000 and d.mean() < 0.05 and np.percentile(d, 99) < 0.5
    mikk = meshbake.bake(path, path, size=32, samples=1, maps="normal", padding=0)
    assert mikk.report["low"]["tangents_replaced"] is True
