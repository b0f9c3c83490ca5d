"""glTF files from other tools (issue 17), each against a hand-built file and a truth the code did not make.

- Mixed UVs: a primitive without TEXCOORD_0 beside one with it keeps both parts' UVs; the UV-less
  part bakes its material's factor colour, the other its texture.
- KHR_texture_transform: the bake equals the analytic texture at the transformed UV, with the
  transform written here from the extension's text (rows [[c, s], [-s, c]], T * R * S; glTF issue
  1563), and equals a file whose UVs were transformed by hand. texCoord 1 (and the extension's
  texCoord override) reads TEXCOORD_1.
- KHR_mesh_quantization: UNSIGNED_SHORT normalized UVs plus the restoring transform give the
  float UVs' bake, on the high and on the low.
- Material extensions: spec-gloss is a warning naming the material; required, an error for
  base-color only. A file of points and lines says so.
"""

from __future__ import annotations

import numpy as np
import pytest
from analytic import flat_grid, grid_faces, texel_uv
from helpers import glb_bytes

import meshbake
from meshbake.core.errors import InputError
from meshbake.io.load import load_mesh
from meshbake.io.png import encode_png

SIZE = 32
RED, BLUE = (0.8, 0.2, 0.1), (0.1, 0.3, 0.9)  # sRGB texel values


def to_linear(c):
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def g(u, v):
    """A smooth texture periodic over the unit square (sRGB values), meshbake's (u, v up) convention."""
    tau = 2 * np.pi
    return np.stack([0.5 + 0.3 * np.sin(tau * u), 0.5 + 0.3 * np.cos(tau * v),
                     0.5 + 0.2 * np.sin(tau * (u + v))], axis=-1)


def g_png(n=64):
    u, v = (np.arange(n) + 0.5) / n, 1 - (np.arange(n) + 0.5) / n
    return encode_png(g(*np.meshgrid(u, v)), bit_depth=8)


def solid_png(rgb):
    return encode_png(np.tile(np.asarray(rgb, float), (4, 4, 1)), bit_depth=8)


def grid(x0=0.0, x1=1.0, n=9):
    t = np.linspace(0, 1, n)
    X, Y = np.meshgrid(x0 + (x1 - x0) * t, t)
    return np.column_stack([X.ravel(), Y.ravel(), np.zeros(n * n)]), grid_faces(n)


def spec_transform(st, offset, rotation, scale):
    """KHR_texture_transform on (N, 2) glTF (s, t): offset + R @ (scale * st), R rows [[c, s], [-s, c]]."""
    c, s = np.cos(rotation), np.sin(rotation)
    a, b = scale[0] * st[:, 0], scale[1] * st[:, 1]
    return np.column_stack([offset[0] + c * a + s * b, offset[1] - s * a + c * b])


class Gltf:
    """A GLB written by hand: one node per primitive, embedded PNGs."""

    def __init__(self):
        self.blob = bytearray()
        self.doc = {"asset": {"version": "2.0"}, "accessors": [], "bufferViews": [], "meshes": [], "nodes": [],
                    "materials": [], "textures": [], "images": []}

    def _view(self, data: bytes) -> int:
        self.blob += b"\0" * (-len(self.blob) % 4)
        self.doc["bufferViews"].append({"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)})
        self.blob += data
        return len(self.doc["bufferViews"]) - 1

    def accessor(self, array, kind, ctype=5126, normalized=False) -> int:
        dtype = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
        a = np.ascontiguousarray(array, dtype=dtype[ctype])
        acc = {"bufferView": self._view(a.tobytes()), "componentType": ctype, "count": len(a), "type": kind}
        if normalized:
            acc["normalized"] = True
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def texture(self, png: bytes) -> int:
        self.doc["images"].append({"bufferView": self._view(png), "mimeType": "image/png"})
        self.doc["textures"].append({"source": len(self.doc["images"]) - 1})
        return len(self.doc["textures"]) - 1

    def material(self, name, factor=(1, 1, 1, 1), texture=None, info=None, extensions=None) -> int:
        pbr = {"baseColorFactor": list(factor)}
        if texture is not None:
            pbr["baseColorTexture"] = {"index": texture, **(info or {})}
        m = {"name": name, "pbrMetallicRoughness": pbr}
        if extensions:
            m["extensions"] = extensions
        self.doc["materials"].append(m)
        return len(self.doc["materials"]) - 1

    def mesh(self, name, vertices, faces, material=None, mode=4, **attributes):
        """``attributes``: TEXCOORD_k=(array (N, 2) in glTF (s, t), ctype, normalized) or an array."""
        attrs = {"POSITION": self.accessor(vertices, "VEC3")}
        for key, value in attributes.items():
            array, ctype, normalized = value if isinstance(value, tuple) else (value, 5126, False)
            attrs[key] = self.accessor(array, "VEC2", ctype, normalized)
        prim = {"attributes": attrs, "mode": mode}
        if faces is not None:
            prim["indices"] = self.accessor(np.asarray(faces).reshape(-1), "SCALAR", 5125)
        if material is not None:
            prim["material"] = material
        self.doc["meshes"].append({"name": name, "primitives": [prim]})
        self.doc["nodes"].append({"name": name, "mesh": len(self.doc["meshes"]) - 1})

    def write(self, path, required=()):
        doc = dict(self.doc, scenes=[{"nodes": list(range(len(self.doc["nodes"])))}],
                   buffers=[{"byteLength": len(self.blob)}])
        if required:
            doc["extensionsUsed"] = doc["extensionsRequired"] = list(required)
        path.write_bytes(glb_bytes(doc, self.blob))
        return path


def st_of(vertices):
    """glTF (s, t) of a vertex at (x, y): meshbake's UV (x, y) (v = 1 - t)."""
    return np.column_stack([vertices[:, 0], 1 - vertices[:, 1]])


def bake_colour(high, low=None, maps="base-color"):
    low = flat_grid(2) if low is None else low
    return meshbake.bake(high, low, size=SIZE, samples=1, maps=maps, padding=0)


# 1. One primitive without TEXCOORD_0 ------------------------------------------------------------

def two_parts(tmp_path):
    f = Gltf()
    tex = f.texture(solid_png(RED))
    v, faces = grid(0.0, 0.5)
    f.mesh("body", v, faces, f.material("paint", texture=tex), TEXCOORD_0=st_of(v))
    v, faces = grid(0.5, 1.0)
    f.mesh("glass", v, faces, f.material("tinted", factor=(0.1, 0.6, 0.2, 1), texture=tex))  # no UVs
    return f.write(tmp_path / "truck.glb")


def test_part_without_uvs_keeps_the_others_uvs_and_bakes_its_factor(tmp_path):
    result = bake_colour(two_parts(tmp_path))
    U, _ = texel_uv(SIZE, SIZE)
    m = result.maps["base_color"]
    left, right = result.valid & (U < 0.5 - 1.5 / SIZE), result.valid & (U > 0.5 + 1.5 / SIZE)
    assert left.sum() > 300 and right.sum() > 300
    assert np.allclose(m[left][:, :3], to_linear(RED), atol=2e-3)  # the texture (one texel value)
    assert np.allclose(m[right][:, :3], [0.1, 0.6, 0.2], atol=1e-6)  # the factor, not factor * texture
    warning = [w for w in result.report["warnings"] if "no UVs" in w]
    assert len(warning) == 1 and "'glass'" in warning[0] and "'body'" not in warning[0]
    assert not any("the high has no UVs" in w for w in result.report["warnings"])


def test_uv_missing_marks_the_faces_and_survives_copies_and_load_many(tmp_path):
    mesh = load_mesh(two_parts(tmp_path))
    labels = mesh.metadata["parts"]["labels"]
    glass = mesh.metadata["parts"]["names"].index("glass")
    assert np.array_equal(mesh.metadata["uv_missing"], labels == glass)
    assert np.allclose(np.asarray(mesh.visual.uv)[np.unique(mesh.faces[labels == glass])], 0.0)
    assert np.array_equal(load_mesh(mesh).metadata["uv_missing"], labels == glass)  # _flatten / _copy
    f = Gltf()
    v, faces = grid(0.0, 1.0, 3)
    f.mesh("plain", v, faces, TEXCOORD_0=st_of(v))
    from meshbake.baking.groups import load_many

    both = load_many([f.write(tmp_path / "plain.glb"), tmp_path / "truck.glb"], "high")
    assert np.array_equal(both.metadata["uv_missing"], np.r_[np.zeros(len(faces), bool), labels == glass])
    f = Gltf()
    f.mesh("a", v, faces)
    f.mesh("b", v + 2, faces)
    none = load_mesh(f.write(tmp_path / "none.glb"))
    assert getattr(none.visual, "uv", None) is None and "uv_missing" not in none.metadata


# 2. KHR_texture_transform, texCoord, quantization -----------------------------------------------

OFFSET, ROTATION, SCALE = (0.2, 0.1), 0.5, (1.5, 0.8)
KHR = {"extensions": {"KHR_texture_transform": {"offset": list(OFFSET), "rotation": ROTATION,
                                                "scale": list(SCALE)}}}


def textured_plane(path, info=None, quantize=False, **uvs):
    f = Gltf()
    v, faces = grid(0.0, 1.0, 9)
    f.mesh("plane", v, faces, f.material("m", texture=f.texture(g_png()), info=info), **uvs)
    return f.write(path)


def truth_after(offset, rotation, scale):
    U, V = texel_uv(SIZE, SIZE)
    st = spec_transform(np.column_stack([U.ravel(), 1 - V.ravel()]), offset, rotation, scale)
    return to_linear(g(st[:, 0], 1 - st[:, 1])).reshape(SIZE, SIZE, 3)


def colour_error(result, truth):
    m = result.maps["base_color"][..., :3]
    return np.abs(m - truth)[result.valid].mean() * 255


def test_texture_transform_matches_the_spec_and_hand_transformed_uvs(tmp_path):
    v, _ = grid(0.0, 1.0, 9)
    moved = bake_colour(textured_plane(tmp_path / "t.glb", info=KHR, TEXCOORD_0=st_of(v)))
    by_hand = bake_colour(textured_plane(tmp_path / "h.glb",
                                         TEXCOORD_0=spec_transform(st_of(v), OFFSET, ROTATION, SCALE)))
    truth = truth_after(OFFSET, ROTATION, SCALE)
    assert colour_error(moved, truth) < 1.5
    assert np.abs(moved.maps["base_color"] - by_hand.maps["base_color"])[moved.valid].max() < 1e-4
    assert colour_error(moved, truth_after(OFFSET, -ROTATION, SCALE)) > 10  # the rotation's sign matters
    assert colour_error(bake_colour(textured_plane(tmp_path / "p.glb", TEXCOORD_0=st_of(v))), truth) > 10


@pytest.mark.parametrize("info", [{"texCoord": 1}, {"extensions": {"KHR_texture_transform": {"texCoord": 1}}}])
def test_tex_coord_1_reads_the_second_uv_set(info, tmp_path):
    v, _ = grid(0.0, 1.0, 9)
    junk = np.column_stack([0.3 * v[:, 1], 0.7 - 0.2 * v[:, 0]])
    result = bake_colour(textured_plane(tmp_path / "t1.glb", info=info, TEXCOORD_0=junk, TEXCOORD_1=st_of(v)))
    assert colour_error(result, truth_after((0, 0), 0.0, (1, 1))) < 1.5


def quantized(st, lo, span, normalized):
    """gltfpack-style UNSIGNED_SHORT UVs (normalized, or integers up to 1023) and the transform restoring them."""
    top = 65535 if normalized else 1023
    q = np.round((st - lo) / span * top).astype(np.uint16)
    scale = span if normalized else span / top
    return (q, 5123, normalized), {"extensions": {"KHR_texture_transform": {"offset": list(lo), "scale": list(scale)}}}


@pytest.mark.parametrize("normalized", [True, False])
def test_quantized_uvs_bake_as_the_float_uvs_on_high_and_low(normalized, tmp_path):
    v, _ = grid(0.0, 1.0, 9)
    st = 0.25 + 0.5 * st_of(v)  # the texture's middle, so the transform is not the identity
    q, info = quantized(st, np.array([0.25, 0.25]), np.array([0.5, 0.5]), normalized)
    float_high = bake_colour(textured_plane(tmp_path / "f.glb", TEXCOORD_0=st))
    quant_high = bake_colour(textured_plane(tmp_path / "q.glb", info=info, TEXCOORD_0=q))
    assert np.abs(float_high.maps["base_color"] - quant_high.maps["base_color"])[float_high.valid].max() < 2e-3
    low = load_mesh(tmp_path / "q.glb")  # as a low: TEXCOORD_0 through the base-colour transform
    step = 0.5 / (65535 if normalized else 1023)  # one quantization step of the 0.5 span
    assert np.abs(np.asarray(low.visual.uv) - np.column_stack([st[:, 0], 1 - st[:, 1]])).max() <= step / 2 + 1e-9
    high = textured_plane(tmp_path / "h.glb", TEXCOORD_0=st_of(v))
    truth = bake_colour(high, low=load_mesh(tmp_path / "f.glb"))
    assert np.abs(bake_colour(high, low=low).maps["base_color"] - truth.maps["base_color"]).max() < 2e-3


def test_normalized_signed_bytes_decode_with_the_minus_one_rule(tmp_path):
    f = Gltf()
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)
    raw = np.array([[-128, 127], [-127, 0], [64, -64], [0, 1]], np.int8)
    f.mesh("q", v, [[0, 1, 2], [1, 3, 2]], TEXCOORD_0=(raw, 5120, True))
    uv = np.asarray(load_mesh(f.write(tmp_path / "b.glb")).visual.uv)
    st = np.maximum(raw / 127.0, -1.0)
    assert np.allclose(uv, np.column_stack([st[:, 0], 1 - st[:, 1]]), atol=1e-12)


# 3. Material extensions -------------------------------------------------------------------------

def spec_gloss(path, required):
    f = Gltf()
    v, faces = grid(0.0, 1.0, 3)
    sg = {"KHR_materials_pbrSpecularGlossiness": {"diffuseFactor": [0.2, 0.9, 0.2, 1]}}
    f.mesh("bottle", v, faces, f.material("WaterBottleMat", extensions=sg), TEXCOORD_0=st_of(v))
    return f.write(path, required=["KHR_materials_pbrSpecularGlossiness"] if required else ())


def test_spec_gloss_is_a_warning_naming_the_material(tmp_path):
    result = bake_colour(spec_gloss(tmp_path / "b.glb", required=False))
    hits = [w for w in result.report["warnings"] if "KHR_materials_pbrSpecularGlossiness" in w]
    assert len(hits) == 1 and "'WaterBottleMat'" in hits[0]


def test_required_spec_gloss_fails_base_color_only(tmp_path):
    path = spec_gloss(tmp_path / "b.glb", required=True)
    with pytest.raises(InputError) as err:
        bake_colour(path)
    message = str(err.value)
    assert message.startswith(str(path)) and "KHR_materials_pbrSpecularGlossiness" in message
    assert "\n" not in message
    assert bake_colour(path, maps="normal").valid.any()


def test_required_texture_transform_and_quantization_are_implemented(tmp_path):
    f = Gltf()
    v, faces = grid(0.0, 1.0, 9)
    f.mesh("plane", v, faces, f.material("m", texture=f.texture(g_png()), info=KHR), TEXCOORD_0=st_of(v))
    required = f.write(tmp_path / "r.glb", required=["KHR_texture_transform", "KHR_mesh_quantization",
                                                     "KHR_materials_emissive_strength"])
    assert colour_error(bake_colour(required), truth_after(OFFSET, ROTATION, SCALE)) < 1.5


# 4. Points and lines ----------------------------------------------------------------------------

def test_points_and_lines_only_says_so_with_the_full_path(tmp_path):
    f = Gltf()
    v, _ = grid(0.0, 1.0, 3)
    f.mesh("cloud", v, None, mode=0)
    f.mesh("wire", v, np.arange(8).reshape(-1, 2), mode=1)
    path = f.write(tmp_path / "points.glb")
    with pytest.raises(InputError) as err:
        load_mesh(path)
    assert str(err.value) == f"{path}: holds only POINTS and LINES primitives, no triangles"
