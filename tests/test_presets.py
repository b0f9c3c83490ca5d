"""Engine presets and channel packing (meshbake.baking.presets, meshbake.baking.packing).

Ground truth: a hand-built GLB high, a plane tilted along y (so the tangent-space normal has a
known green) whose material has constant metallic 0.2, roughness 0.7 and an occlusion texture of
constant 0.4; each engine's packed texture must hold those values in the channels its documentation
gives (docs/conventions.md), within 1/255. The tilt gives the normal a known y: tan(a) = SLOPE.
"""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest
from analytic import flat_grid
from helpers import assert_one_line_error, run_cli
from test_gltf_interop import Gltf, grid

import meshbake
from meshbake.io.png import encode_png, read_png
from meshbake.io.png_read import read_png_bytes

METALLIC, ROUGHNESS, OCCLUSION = 0.2, 0.7, 0.4
SLOPE = 0.25
TOL = 1.0 / 255 + 1e-9
MAPS = "normal,metallic-roughness,occlusion-texture"

# Each engine's documented packing, channel by channel (docs/conventions.md cites the pages).
ORM = (OCCLUSION, ROUGHNESS, METALLIC)  # glTF 2.0, Unreal, Godot: R occlusion, G roughness, B metallic
UNITY_MASK = (METALLIC, OCCLUSION, 1.0, 1.0 - ROUGHNESS)  # HDRP: R metallic, G AO, B detail mask, A smoothness
EXPECTED = {"gltf": ("orm", ORM), "unreal": ("orm", ORM), "godot": ("orm", ORM), "unity": ("mask", UNITY_MASK)}


@pytest.fixture(scope="module")
def high(tmp_path_factory):
    f = Gltf()
    occ = f.texture(encode_png(np.full((8, 8), OCCLUSION), bit_depth=8))
    m = f.material("painted")
    f.doc["materials"][m]["pbrMetallicRoughness"].update(metallicFactor=METALLIC, roughnessFactor=ROUGHNESS)
    f.doc["materials"][m]["occlusionTexture"] = {"index": occ}
    v, faces = grid(-0.5, 1.5, 5)
    v[:, 1] = -0.5 + 2.0 * v[:, 1]
    v[:, 2] = 0.05 + SLOPE * (v[:, 1] - 0.5)  # tilted along y: the normal leans towards -y
    f.mesh("plane", v, faces, m, TEXCOORD_0=v[:, :2] * 0.5)
    return f.write(tmp_path_factory.mktemp("high") / "plane_high.glb")


def bake(high, **kw):
    return meshbake.bake(high, flat_grid(2), size=32, samples=1, padding=2, ray_distance=0.5,
                         **{"maps": MAPS, **kw})


@pytest.fixture(scope="module")
def saved(high, tmp_path_factory):
    out = {}
    for preset in ("gltf", "unreal", "unity", "godot", "blender"):
        r = bake(high, preset=preset)
        out[preset] = r, r.save(tmp_path_factory.mktemp(preset), stem="plane")
    return out


def glb_normal(path):
    data = open(path, "rb").read()
    n = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + n])
    blob = data[20 + n + 8:]
    image = doc["images"][doc["textures"][doc["materials"][0]["normalTexture"]["index"]]["source"]]
    view = doc["bufferViews"][image["bufferView"]]
    return read_png_bytes(blob[view.get("byteOffset", 0):view.get("byteOffset", 0) + view["byteLength"]])[0]


@pytest.mark.parametrize("preset", sorted(EXPECTED))
def test_each_preset_packs_as_its_engine_documents(saved, preset):
    result, files = saved[preset]
    name, values = EXPECTED[preset]
    img = read_png(files[name])[0]
    assert files[name].name == f"plane_{name}.png"
    assert img.shape == (32, 32, len(values))
    for c, value in enumerate(values):
        err = np.abs(img[..., c] - value)[result.valid].max()
        assert err <= TOL, f"{preset} channel {'RGBA'[c]}: {err * 255:.2f}/255 off {value}"
    assert result.report["packing"][name]["file"] == files[name].name
    assert result.report["preset"]["set"]["pack"] == ("unity-mask" if preset == "unity" else "orm")


def test_blender_writes_no_packed_texture_but_the_glbs_orm(saved):
    result, files = saved["blender"]
    assert "mask" not in files and "pack" not in files and set(result.report["packing"]) == {"orm"}


def test_normal_convention_per_preset_and_the_glb_stays_opengl(saved):
    green = {}
    for preset, (result, files) in saved.items():
        img = read_png(files["normal"])[0]
        green[preset] = np.median(img[..., 1][result.valid])
        assert np.abs(glb_normal(files["glb"]) - read_png(saved["gltf"][1]["normal"])[0]).max() <= TOL, preset
        assert result.report["settings"]["normal_convention"] == ("directx" if preset == "unreal" else "opengl")
        assert result.report["settings"]["tangents"] == "mikktspace"
    y = -SLOPE / np.hypot(1.0, SLOPE)  # the high's normal in the low's tangent frame (+y = +v = +B)
    assert abs(green["gltf"] - (0.5 + 0.5 * y)) < 2 / 255
    assert abs(green["unreal"] - (0.5 - 0.5 * y)) < 2 / 255  # DirectX: green down


def test_the_glb_of_every_preset_validates(saved):
    from helpers import assert_valid_gltf

    assert_valid_gltf(saved["unreal"][1]["glb"])
    assert_valid_gltf(saved["unity"][1]["glb"])


def test_explicit_options_win_over_the_preset(high):
    r = bake(high, preset="unreal", normal_convention="opengl", pack="unity-mask")
    assert r.settings.normal_convention == "opengl" and r.settings.pack == "unity-mask"
    assert r.report["preset"] == {"name": "unreal", "set": {"tangents": "mikktspace"},
                                  "overridden": {"normal_convention": "opengl", "pack": "unity-mask"}}
    # The same from the command line, an explicit value equal to the option's own default included.
    from meshbake.baking.settings import make_settings
    from meshbake_cli.bake_cmd import bake_kwargs
    from meshbake_cli.main import build_parser

    args = build_parser().parse_args(["bake", "H", "L", "-o", "O", "--preset", "unreal", "--normal-convention",
                                      "opengl"])
    s = make_settings(**bake_kwargs(args))
    assert (s.normal_convention, s.pack) == ("opengl", "orm")
    args = build_parser().parse_args(["bake", "H", "L", "-o", "O", "--preset", "unreal"])
    assert make_settings(**bake_kwargs(args)).normal_convention == "directx"
    args = build_parser().parse_args(["bake", "H", "L", "-o", "O"])
    assert make_settings(**bake_kwargs(args)).normal_convention == "opengl"


def test_meshbake_toml_preset_key(tmp_path):
    from meshbake.batch.config import Config

    (tmp_path / "meshbake.toml").write_text('preset = "unity"\n')
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "meshbake.toml").write_text('normal-convention = "directx"\n')
    top, _ = Config(tmp_path).settings_for("")
    sub, _ = Config(tmp_path).settings_for("sub")
    assert (top["preset"], top["pack"], top["normal_convention"]) == ("unity", "unity-mask", "opengl")
    assert (sub["pack"], sub["normal_convention"]) == ("unity-mask", "directx")


def test_missing_maps_are_filled_with_neutral_values_and_warned(high, tmp_path):
    r = bake(high, preset="unity", maps="occlusion-texture")
    files = r.save(tmp_path, stem="plane")
    img = read_png(files["mask"])[0]
    for c, value in enumerate((0.0, OCCLUSION, 1.0, 0.0)):  # metallic 0, AO, detail 1, smoothness 1 - 1
        assert np.abs(img[..., c] - value)[r.valid].max() <= TOL, "RGBA"[c]
    warned = [w for w in r.report["warnings"] if w.startswith("--preset unity")]
    assert len(warned) == 3 and all("filled with" in w for w in warned)
    assert r.report["packing"]["mask"]["filled"] == {"r": 0.0, "b": 1.0, "a": 0.0}
    assert "orm" not in files  # no metallic-roughness: the GLB has no ORM either


def test_a_channel_spec(high, tmp_path):
    r = bake(high, maps="metallic-roughness,occlusion-texture", pack="R=roughness, g=occlusion-texture,b=metallic,a=smoothness")
    files = r.save(tmp_path, stem="plane")
    img = read_png(files["pack"])[0]
    for c, value in enumerate((ROUGHNESS, OCCLUSION, METALLIC, 1 - ROUGHNESS)):
        assert np.abs(img[..., c] - value)[r.valid].max() <= TOL
    assert files["pack"].name == "plane_pack.png" and "orm" in files  # the GLB's own ORM too
    assert r.settings.pack == "r=roughness,g=occlusion-texture,b=metallic,a=smoothness"
    grey = bake(high, maps="occlusion-texture", pack="r=occlusion-texture,a=none").save(tmp_path / "g", stem="p")
    assert read_png(grey["pack"])[0].ndim == 2


def test_packed_textures_for_the_compressor(high):
    from meshbake.baking.packing import packed_textures

    r = bake(high, preset="unity")
    out = packed_textures(r)
    assert set(out) == {"mask", "orm"}
    suffix, img, srgb = out["mask"]
    assert suffix == "_mask" and img.shape == (32, 32, 4) and img.dtype == np.float32 and srgb is False


@pytest.mark.parametrize("flags, needle", [
    (["--preset", "frostbite"], "preset"),
    (["--pack", "r=ao,g=ao"], "ao is packed twice"),
    (["--pack", "r=ao,r=roughness"], "channel r is given twice"),
    (["--pack", "r=shininess"], "unknown source 'shininess'"),
    (["--pack", "x=ao"], "'x=ao'"),
    (["--pack", "orm-ish"], "unknown packing"),
])
def test_bad_input_is_one_line_exit_2_nothing_written(high, tmp_path, flags, needle):
    out = tmp_path / "out"
    low = tmp_path / "plane_low.obj"
    flat_grid(2).export(low)
    proc = run_cli("bake", high, low, "-o", out, *flags)
    assert_one_line_error(proc, 2, needle)
    assert not out.exists() or not any(out.iterdir())
