"""The material maps (metallic-roughness, emissive, occlusion-texture) and the GLB's whole material,
against ground truth meshbake did not make.

- A flat high whose textures are smooth periodic functions of glTF's (s, t), written to PNGs
  here, each read through its own texCoord (TEXCOORD_1 and 0) and KHR_texture_transform. The
  low is the same square with other UVs (transposed and shrunk). Truth: the functions at the
  transform (the spec's formula, written here) of the high's UVs at each texel's surface point,
  times the factors, compared as the 8-bit files store them, away from chart borders.
- ORM: R is the chosen occlusion (the high's texture; ao is 1 on an open plane), G and B the
  metallic-roughness. The Khronos validator checks the GLB (0 errors, 0 warnings).
- OBJ/MTL: Pm / Pr / Ke factors and a map_Pr texture.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from analytic import flat_grid, texel_uv
from test_gltf_interop import Gltf, grid, spec_transform, to_linear

import meshbake
from meshbake.core.errors import InputError
from meshbake.io.png import encode_png, read_png

SIZE = 64
TAU = 2 * np.pi
BC_KHR = {"texCoord": 1, "offset": [0.2, 0.1], "rotation": 0.5, "scale": [1.5, 0.8]}
MR_KHR = {"texCoord": 1, "offset": [-0.3, 0.4], "rotation": -1.1, "scale": [0.7, 1.3]}
EM_KHR = {"offset": [0.1, -0.2], "rotation": 2.0, "scale": [1.2, 1.2]}  # reads TEXCOORD_0
MR_FACTORS = (0.9, 0.8)  # metallic, roughness
EMISSIVE, STRENGTH = (0.5, 0.4, 0.3), 2.0
OCC_STRENGTH = 0.5


def bc(s, t):  # sRGB values
    return np.stack([0.5 + 0.3 * np.sin(TAU * s), 0.5 + 0.3 * np.cos(TAU * t), 0.5 + 0.2 * np.sin(TAU * (s + t))], -1)


def mr(s, t):  # linear: R unused, G roughness, B metallic
    return np.stack([np.zeros_like(s), 0.5 + 0.4 * np.cos(TAU * (s - t)), 0.5 + 0.4 * np.sin(TAU * t)], -1)


def em(s, t):  # sRGB values
    return np.stack([0.6 + 0.3 * np.sin(TAU * t), 0.5 + 0.3 * np.sin(TAU * (s + 2 * t)), 0.4 + 0.3 * np.cos(TAU * s)], -1)


def occ(s, t):
    return np.repeat((0.6 + 0.3 * np.sin(TAU * (s + t)))[..., None], 3, -1)


def png_of(f, n=128):
    s = (np.arange(n) + 0.5) / n  # glTF: row 0 is t = 0
    S, T = np.meshgrid(s, s)
    return encode_png(f(S, T), bit_depth=8)


def uv0(v):  # TEXCOORD_0 (glTF s, t) of a point (x, y)
    return np.column_stack([0.3 + 0.5 * v[:, 0], 0.9 - 0.6 * v[:, 1]])


def uv1(v):
    return np.column_stack([0.8 * v[:, 1] + 0.1, 0.2 + 0.7 * v[:, 0]])


def khr(d):
    return {"extensions": {"KHR_texture_transform": {k: v for k, v in d.items()}}}


def high_glb(path, mr_png=None, emissive_texcoord=None):
    f = Gltf()
    bct, mrt, emt, oct_ = (f.texture(png_of(g)) for g in (bc, mr, em, occ))
    if mr_png is not None:
        f.doc["images"][1] = {"bufferView": f._view(mr_png), "mimeType": "image/png"}
    m = f.material("painted", texture=bct, info=khr(BC_KHR))
    em_ref = {"index": emt, **khr(EM_KHR)} if emissive_texcoord is None else {"index": emt, "texCoord": emissive_texcoord}
    f.doc["materials"][m].update(
        emissiveFactor=list(EMISSIVE), emissiveTexture=em_ref, occlusionTexture={"index": oct_, "strength": OCC_STRENGTH},
        extensions={"KHR_materials_emissive_strength": {"emissiveStrength": STRENGTH}}, alphaMode="MASK",
        alphaCutoff=0.3, doubleSided=True)
    f.doc["materials"][m]["pbrMetallicRoughness"].update(
        metallicFactor=MR_FACTORS[0], roughnessFactor=MR_FACTORS[1], metallicRoughnessTexture={"index": mrt, **khr(MR_KHR)})
    f.doc["extensionsUsed"] = ["KHR_texture_transform", "KHR_materials_emissive_strength"]
    v, faces = grid(0.0, 1.0, 9)
    f.mesh("plane", v, faces, m, TEXCOORD_0=uv0(v), TEXCOORD_1=uv1(v))
    return f.write(path)


def low_mesh():
    """The unit square, UVs transposed into [0.1, 0.9]^2 (other UVs than the high's)."""
    low = flat_grid(2)
    xy = np.asarray(low.vertices)[:, :2]
    low.visual.uv = 0.1 + 0.8 * xy[:, ::-1]
    return low


def texel_points():
    """(x, y) of every texel centre's surface point, and the texels 2 texels away from the chart border."""
    U, V = texel_uv(SIZE, SIZE)
    x, y = (V - 0.1) / 0.8, (U - 0.1) / 0.8
    margin = 2.0 / (0.8 * SIZE)
    inside = (x > margin) & (x < 1 - margin) & (y > margin) & (y < 1 - margin)
    return np.column_stack([x.ravel(), y.ravel()]), inside


def sampled(f, uv, spec):
    """The texture function at the KHR_texture_transform (``spec``) of UVs ``uv`` (N, 2): (H, W, 3)."""
    st = spec_transform(uv, spec["offset"], spec["rotation"], spec["scale"])
    return f(st[:, 0], st[:, 1]).reshape(SIZE, SIZE, 3)


def truths():
    p, inside = texel_points()
    v = np.column_stack([p, np.zeros(len(p))])
    srgb = lambda c: np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.clip(c, 0, 1) ** (1 / 2.4) - 0.055)
    m = sampled(mr, uv1(v), MR_KHR)
    metal_rough = np.stack([np.ones(m.shape[:2]), MR_FACTORS[1] * m[..., 1], MR_FACTORS[0] * m[..., 2]], -1)
    emissive = srgb(np.clip(np.array(EMISSIVE) * STRENGTH * to_linear(sampled(em, uv0(v), EM_KHR)), 0, 1))
    occlusion = 1 + OCC_STRENGTH * (occ(*uv0(v).T)[:, 0].reshape(SIZE, SIZE) - 1)
    return {"base_color": sampled(bc, uv1(v), BC_KHR), "metallic_roughness": metal_rough, "emissive": emissive,
            "occlusion_texture": occlusion}, inside


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    folder = tmp_path_factory.mktemp("material")
    high = high_glb(folder / "high.glb")
    result = meshbake.bake(high, low_mesh(), size=SIZE, samples=1, padding=2,
                           maps="base-color,metallic-roughness,emissive,occlusion-texture,ao", ao_rays=16)
    return result, result.save(folder / "out", stem="plane")


def errors_255(png, truth, inside):
    img = read_png(png)[0]  # [0, 1]
    err = np.abs((img[..., :3] if truth.ndim == 3 else img) - truth)[inside] * 255
    return err.mean(), np.percentile(err, 99)


@pytest.mark.parametrize("name", ["base_color", "metallic_roughness", "emissive"])
def test_texture_maps_match_the_textures_at_the_surface_points(baked, name):
    result, files = baked
    truth, inside = truths()
    mean, p99 = errors_255(files[name], truth[name], inside)
    assert mean < 1.5 and p99 < 4, (name, mean, p99)
    assert inside.sum() > 0.5 * SIZE * SIZE


def test_occlusion_texture_and_orm_packing(baked, tmp_path):
    result, files = baked
    truth, inside = truths()
    mean, p99 = errors_255(files["occlusion_texture"], truth["occlusion_texture"], inside)
    assert mean < 1.5 and p99 < 4, (mean, p99)
    orm = read_png(files["orm"])[0]
    assert np.abs(orm[..., 0] - truth["occlusion_texture"])[inside].mean() < 1.5 / 255  # multiply: ao is 1 here
    mr_png = read_png(files["metallic_roughness"])[0]
    assert np.array_equal(orm[..., 1:], mr_png[..., 1:])
    assert np.all(mr_png[..., 0] == 1.0)
    material = result.report["material"]
    assert material["occlusion"] == "multiply" and material["orm"] == "plane_orm.png"
    assert material["source"] == "painted" and material["alpha_mode"] == "MASK"


def test_the_occlusion_option_chooses_what_the_glb_uses(baked, tmp_path):
    high = high_glb(tmp_path / "high.glb")
    result = meshbake.bake(high, low_mesh(), size=32, samples=1, padding=2, occlusion="baked", ao_rays=16,
                           maps="metallic-roughness,occlusion-texture,ao")
    files = result.save(tmp_path / "out", stem="plane")
    orm = read_png(files["orm"])[0]
    assert result.report["material"]["occlusion"] == "baked" and orm[..., 0][result.valid].min() > 0.99  # open plane


def test_glb_carries_the_whole_material_and_validates(baked):
    from gltf_validator import ValidatorUnavailable, format_messages, validate

    result, files = baked
    doc = gltf_json(files["glb"])
    m = doc["materials"][0]
    pbr = m["pbrMetallicRoughness"]
    assert pbr["metallicRoughnessTexture"]["index"] == m["occlusionTexture"]["index"]  # one ORM texture
    assert {"baseColorTexture", "metallicRoughnessTexture"} <= set(pbr) and "emissiveTexture" in m
    assert m["emissiveFactor"] == [1, 1, 1] and pbr["metallicFactor"] == 1 and pbr["roughnessFactor"] == 1
    assert m["alphaMode"] == "MASK" and m["alphaCutoff"] == pytest.approx(0.3) and m["doubleSided"] is True
    assert len(doc["images"]) == len({t["source"] for t in doc["textures"]}) == 3  # base colour, ORM, emissive
    try:
        issues = validate(files["glb"])
    except ValidatorUnavailable as exc:
        pytest.skip(str(exc))
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, format_messages(issues)


def gltf_json(path):
    data = path.read_bytes()
    n = int.from_bytes(data[12:16], "little")
    return json.loads(data[20:20 + n])


def test_undecodable_texture_fails_only_the_maps_that_read_it(tmp_path):
    high = high_glb(tmp_path / "bad.glb", mr_png=b"\x89PNG\r\n\x1a\n not really")
    with pytest.raises(InputError) as exc:
        meshbake.bake(high, low_mesh(), size=32, samples=1, maps="metallic-roughness")
    message = str(exc.value)
    assert "'painted'" in message and "image 1" in message and "\n" not in message
    ok = meshbake.bake(high, low_mesh(), size=32, samples=1, maps="base-color,emissive,normal")
    assert set(ok.maps) == {"base_color", "emissive", "normal"}


def test_tex_coord_the_primitive_lacks_is_an_error_for_its_map_only(tmp_path):
    high = high_glb(tmp_path / "t2.glb", emissive_texcoord=2)
    with pytest.raises(InputError) as exc:
        meshbake.bake(high, low_mesh(), size=32, samples=1, maps="emissive")
    message = str(exc.value)
    assert "'painted'" in message and "emissive" in message and "TEXCOORD_2" in message
    assert "metallic_roughness" in meshbake.bake(high, low_mesh(), size=32, samples=1, maps="metallic-roughness").maps


def test_obj_mtl_pbr_factors_and_map_pr(tmp_path):
    from test_maps_transfer import write_obj

    n = 64
    rough = np.linspace(0.2, 0.9, n)[None, :].repeat(n, 0)  # rises with u
    (tmp_path / "rough.png").write_bytes(encode_png(np.repeat(rough[..., None], 3, -1), bit_depth=8))
    (tmp_path / "high.mtl").write_text("newmtl steel\nKd 1 1 1\nPm 0.3\nPr 0.5\nmap_Pr rough.png\nKe 0.2 0.4 0.6\n"
                                       "newmtl plain\nKd 1 1 1\n")
    high = flat_grid(9)
    faces = np.asarray(high.faces)
    materials = np.where(np.asarray(high.triangles_center)[:, 0] < 0.5, "steel", "plain")
    obj = write_obj(tmp_path / "high.obj", high.vertices, faces, uv=np.asarray(high.visual.uv),
                    materials=materials, mtllib="high.mtl")
    result = meshbake.bake(obj, flat_grid(2), size=32, samples=1, padding=0, maps="metallic-roughness,emissive")
    U, _ = texel_uv(32, 32)
    left, right = result.valid & (U < 0.5 - 1.5 / 32), result.valid & (U > 0.5 + 1.5 / 32)
    m, e = result.maps["metallic_roughness"], result.maps["emissive"]
    truth = 0.5 * (0.2 + 0.7 * (U * n - 0.5) / (n - 1))
    assert np.abs(m[..., 1] - truth)[left].max() < 2 / 255 and np.allclose(m[..., 2][left], 0.3)
    assert np.allclose(e[left], [0.2, 0.4, 0.6]) and np.allclose(e[right], 0.0)
    assert np.allclose(m[..., 2][right], 0.0) and np.allclose(m[..., 1][right], 1.0)  # no Pm: dielectric
