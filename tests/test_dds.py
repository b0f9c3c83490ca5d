"""--compress bc: DDS files checked with a decoder written here (BC4/BC5 in numpy) or Pillow's (BC7),
never the encoder's; mips against box means computed here; Toksvig against his formula; --padding fill.

Measured (64^2, etcpak 0.9.15): BC5 level 0 p99 0.93 deg from the PNG's normals; mips 1.1 deg at
32^2, 1.8 deg at 16^2 and 8^2, where one block spans the bumps' slopes (each block the least-squares
best of its endpoint pairs, which test_small_levels_are_the_best_bc4_blocks checks against trying all
65536; etcpak's own blocks were 1.7, 3.0 and 3.0 deg); every level's x^2 + y^2 <= 0.12 (Z exists,
unit); BC7 sRGB base colour 41.0 dB with etcpak's portable build, 40.9 dB with its AVX-512 one;
Toksvig roughness at mip 4 0.710 for 0.708 expected (+0.3%), 0.400 where flat.
"""

from __future__ import annotations

import io
import struct
import sys
from types import SimpleNamespace

import numpy as np
import pytest
from analytic import flat_grid, heightfield_mesh, unit
from helpers import assert_one_line_error, assert_valid_gltf, run_cli

import meshbake
from meshbake.core.errors import UsageError
from meshbake.io.png import encode_png, read_png

pytest.importorskip("etcpak")
Image = pytest.importorskip("PIL.Image")

SIZE = 64
DXGI = {"BC4_UNORM": 80, "BC5_UNORM": 83, "BC7_UNORM": 98, "BC7_UNORM_SRGB": 99}
BLOCK = {80: 8, 83: 16, 98: 16, 99: 16}


# --- the test's own DDS reader and BC4/BC5 decoder ---------------------------------------------

def dds_levels(data: bytes) -> tuple:
    """(header fields, [(w, h, level bytes)]) read with struct from the DDS / DX10 layout."""
    assert data[:4] == b"DDS "
    size, flags, height, width, linear, depth, mips = struct.unpack_from("<7I", data, 4)
    pf_size, pf_flags, fourcc = struct.unpack_from("<II4s", data, 76)
    caps = struct.unpack_from("<I", data, 108)[0]
    dxgi, dim, misc, array_size, misc2 = struct.unpack_from("<5I", data, 128)
    head = dict(size=size, flags=flags, width=width, height=height, linear=linear, mips=mips, pf_size=pf_size,
                pf_flags=pf_flags, fourcc=fourcc, caps=caps, dxgi=dxgi, dim=dim, array_size=array_size)
    out, offset, w, h = [], 148, width, height
    for _ in range(mips):
        n = -(-w // 4) * -(-h // 4) * BLOCK[dxgi]
        out.append((w, h, data[offset:offset + n]))
        offset, w, h = offset + n, max(1, w // 2), max(1, h // 2)
    assert offset == len(data), "the file holds exactly the levels its header counts"
    return head, out


def decode_bc4(blocks: np.ndarray) -> np.ndarray:
    """(N, 8) uint8 BC4 blocks -> (N, 16) values in [0, 1] (D3D's BC4_UNORM palette)."""
    r0, r1 = blocks[:, 0].astype(np.float64), blocks[:, 1].astype(np.float64)
    i = np.arange(8)[None, :]
    eight = ((7 - (i - 1)) * r0[:, None] + (i - 1) * r1[:, None]) / 7  # i = 2..7
    six = ((5 - (i - 1)) * r0[:, None] + (i - 1) * r1[:, None]) / 5  # i = 2..5
    six[:, 6], six[:, 7] = 0.0, 255.0
    palette = np.where((r0 > r1)[:, None], eight, six)
    palette[:, 0], palette[:, 1] = r0, r1
    bits = np.zeros(len(blocks), dtype=np.uint64)
    for k in range(6):
        bits |= blocks[:, 2 + k].astype(np.uint64) << np.uint64(8 * k)
    idx = (bits[:, None] >> (np.uint64(3) * np.arange(16, dtype=np.uint64))) & np.uint64(7)
    return np.take_along_axis(palette, idx.astype(np.int64), axis=1) / 255.0


def decode_level(w, h, data, dxgi) -> np.ndarray:
    """One BC4 (H, W) or BC5 (H, W, 2) level, decoded here."""
    bw, bh = -(-w // 4), -(-h // 4)
    raw = np.frombuffer(data, dtype=np.uint8).reshape(bh * bw, -1)
    channels = [decode_bc4(raw[:, 8 * c:8 * c + 8]) for c in range(raw.shape[1] // 8)]
    img = np.stack(channels, -1).reshape(bh, bw, 4, 4, -1).transpose(0, 2, 1, 3, 4).reshape(4 * bh, 4 * bw, -1)
    img = img[:h, :w]
    return img[..., 0] if dxgi == DXGI["BC4_UNORM"] else img


def pillow_level(head, w, h, data) -> np.ndarray:
    """One BC7 level decoded by Pillow: a one-level DX10 DDS built here around the level's blocks."""
    header = struct.pack("<7I44x", 124, 0x1 | 0x2 | 0x4 | 0x1000 | 0x80000, h, w, len(data), 0, 1)
    header += struct.pack("<II4s5I", 32, 0x4, b"DX10", 0, 0, 0, 0, 0) + struct.pack("<5I", 0x1000, 0, 0, 0, 0)
    dx10 = struct.pack("<5I", head["dxgi"], 3, 0, 1, 0)
    return np.asarray(Image.open(io.BytesIO(b"DDS " + header + dx10 + data)).convert("RGBA"), dtype=np.float64) / 255


def box(a: np.ndarray, k: int) -> np.ndarray:
    """The mean over 2^k x 2^k footprints (power-of-two maps), written here."""
    f = 2 ** k
    h, w = a.shape[:2]
    return a.reshape(h // f, f, w // f, f, *a.shape[2:]).mean(axis=(1, 3))


# --- bakes --------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def normal_bake(tmp_path_factory):
    out = tmp_path_factory.mktemp("bc_normal")
    result = meshbake.bake(heightfield_mesh(96), flat_grid(2), size=SIZE, samples=1, maps="normal,ao,height",
                           ao_rays=8, compress="bc", padding="fill")
    return result, result.save(out, stem="n")


def test_headers_formats_and_full_mip_chains(normal_bake):
    result, files = normal_bake
    expect = {"normal.dds": "BC5_UNORM", "ao.dds": "BC4_UNORM", "height.dds": "BC4_UNORM"}
    for key, fmt in expect.items():
        assert files[key].name == files[key.split(".")[0]].name[:-4] + ".dds"  # named like the PNG
        head, levels = dds_levels(files[key].read_bytes())
        assert head["size"] == 124 and head["pf_size"] == 32 and head["fourcc"] == b"DX10" and head["pf_flags"] == 4
        assert head["dxgi"] == DXGI[fmt] and head["dim"] == 3 and head["array_size"] == 1
        assert head["mips"] == 7 and (levels[-1][0], levels[-1][1]) == (1, 1)  # 64 .. 1
        assert head["flags"] & 0x20000 and head["caps"] & 0x400000 and head["caps"] & 0x8
        assert head["linear"] == len(levels[0][2])
        assert result.report["compressed"][key.split(".")[0]]["mips"] == 7
    assert_valid_gltf(files["glb"])  # the GLB is unchanged: PNG textures


def test_bc5_normals_within_a_degree_and_every_level_unit(normal_bake):
    result, files = normal_bake
    png, _ = read_png(files["normal"])
    truth = unit(png * 2 - 1)
    head, levels = dds_levels(files["normal.dds"].read_bytes())
    worst_level = 0.0
    for k, (w, h, data) in enumerate(levels):
        xy = decode_level(w, h, data, head["dxgi"]) * 2 - 1
        r2 = np.sum(xy ** 2, axis=-1)
        assert r2.max() <= 1.02, k  # Z = sqrt(1 - x^2 - y^2) exists: the stored normal is unit (+-1%)
        n = np.dstack([xy, np.sqrt(np.clip(1 - r2, 0, 1))])
        if k == 0:
            err = np.degrees(np.arccos(np.clip(np.sum(n * truth, -1), -1, 1)))
            assert np.percentile(err, 99) <= 1.0, np.percentile(err, 99)
        elif w >= 4:  # the renormalised mean of the PNG's normals (this test's own box)
            ref = unit(box(truth, k))
            err = np.degrees(np.arccos(np.clip(np.sum(n * ref, -1), -1, 1)))
            worst_level = max(worst_level, np.percentile(err, 99))
    assert worst_level <= 2.0, worst_level  # 16^2 and 8^2: one block spans the slopes, 1.8 deg (etcpak's: 3.0)


def test_normal_levels_are_renormalised_not_shortened():
    """Texels alternating +60 and -20 deg tilts: the mean normal's length is 0.77; stored without
    renormalising, its XY would put the rebuilt normal 5 deg off the mean direction (20 deg)."""
    from meshbake.baking.compressed import textures

    result = bump_result(False)
    y, x = np.mgrid[0:SIZE, 0:SIZE]
    a = np.radians(np.where((x + y) % 2 == 0, 60.0, -20.0))
    result.maps["normal"] = np.dstack([np.sin(a), np.zeros_like(a), np.cos(a)])
    head, levels = dds_levels(textures(result, "baked")["normal"])
    assert head["dxgi"] == DXGI["BC5_UNORM"] and len(levels) == 7
    for k, (w, h, data) in enumerate(levels[1:], 1):
        xy = decode_level(w, h, data, head["dxgi"]) * 2 - 1
        tilt = np.degrees(np.arcsin(np.clip(np.hypot(xy[..., 0], xy[..., 1]), 0, 1)))
        assert np.abs(tilt - 20.0).max() <= 1.0, (k, tilt)  # the renormalised mean: 20 deg
        assert np.sum(xy ** 2, -1).max() <= 1.02
    plain = np.degrees(np.arcsin(np.mean(np.sin(a))))
    assert abs(plain - 20.0) > 4.0  # what an unrenormalised mip would show


def test_bc4_levels_are_box_means_of_the_png(normal_bake):
    _, files = normal_bake
    png, _ = read_png(files["ao"])
    head, levels = dds_levels(files["ao.dds"].read_bytes())
    for k, (w, h, data) in enumerate(levels[:5]):
        err = np.abs(decode_level(w, h, data, head["dxgi"]) - box(png, k))
        assert err.max() <= 6 / 255, (k, err.max())


# --- UDIM: every tile gets its DDS files and its packed texture -----------------------------------

def two_tile_low():
    """The unit square as 2 x 2 quads, u doubled: x in [0, 0.5] is tile 1001, [0.5, 1] tile 1002."""
    low = flat_grid(3)
    low.visual = type(low.visual)(uv=low.vertices[:, :2] * [2.0, 1.0])
    return low


@pytest.fixture(scope="module")
def udim_bake(tmp_path_factory):
    out = tmp_path_factory.mktemp("bc_udim")
    result = meshbake.bake(heightfield_mesh(96), two_tile_low(), size=32, samples=1, maps="normal,ao,height",
                           ao_rays=8, compress="bc", padding="fill", udim="on", pack="r=ao,g=height")
    return result, result.save(out, stem="u")


def test_udim_tiles_each_get_their_dds(udim_bake):
    result, files = udim_bake
    assert result.report["udim"]["tiles"] == [1001, 1002]
    assert not any("DDS" in w or "PNG only" in w for w in result.report["warnings"])
    for tile in (1001, 1002):
        for key in ("normal", "ao", "height"):
            dds_path = files[f"{key}.{tile}.dds"]
            assert dds_path.name == f"u_{key}.{tile}.dds" == files[f"{key}.{tile}"].name[:-4] + ".dds"
            head, levels = dds_levels(dds_path.read_bytes())
            assert head["mips"] == 6 and head["width"] == head["height"] == 32
            entry = result.report["udim"]["per_tile"][str(tile)]
            assert entry["compressed"][key]["file"] == dds_path.name and entry["maps"][key]["dds"] == dds_path.name
        png, _ = read_png(files[f"normal.{tile}"])
        head, levels = dds_levels(files[f"normal.{tile}.dds"].read_bytes())
        xy = decode_level(*levels[0], head["dxgi"]) * 2 - 1
        n = np.dstack([xy, np.sqrt(np.clip(1 - np.sum(xy ** 2, -1), 0, 1))])
        err = np.degrees(np.arccos(np.clip(np.sum(n * unit(png * 2 - 1), -1), -1, 1)))
        assert np.percentile(err, 99) <= 1.0, (tile, np.percentile(err, 99))  # this tile's own normals
        ao, _ = read_png(files[f"ao.{tile}"])
        head, levels = dds_levels(files[f"ao.{tile}.dds"].read_bytes())
        assert np.abs(decode_level(*levels[0], head["dxgi"]) - ao).max() <= 6 / 255
    a, b = (read_png(files[f"normal.{t}"])[0] for t in (1001, 1002))
    assert np.abs(a - b).max() > 0.1  # two halves of the bumps: a tile written twice would not tell
    assert result.report["compressed"]["normal"]["file"] == "u_normal.1001.dds"  # the first tile's


def test_udim_tiles_each_get_their_packed_texture(udim_bake):
    result, files = udim_bake
    for tile in (1001, 1002):
        path = files[f"pack.{tile}"]
        assert path.name == f"u_pack.{tile}.png"
        assert result.report["udim"]["per_tile"][str(tile)]["packing"]["pack"]["file"] == path.name
        packed, _ = read_png(path)
        ao, _ = read_png(files[f"ao.{tile}"])
        height, _ = read_png(files[f"height.{tile}"])
        assert np.abs(packed[..., 0] - ao).max() <= 1 / 255  # R: this tile's ao, G: its height (8-bit)
        assert np.abs(packed[..., 1] - height).max() <= 1 / 255 + 1e-9
    assert result.report["packing"]["pack"]["file"] == "u_pack.1001.png"


# --- base colour: BC7 sRGB, PSNR against the PNG --------------------------------------------------

def colours(u, v):
    tau = 2 * np.pi
    return np.stack([0.5 + 0.3 * np.sin(tau * u), 0.5 + 0.3 * np.cos(tau * v), 0.5 + 0.2 * np.sin(tau * (u + v))], -1)


def textured_high(folder):
    n = 128
    U, V = np.meshgrid((np.arange(n) + 0.5) / n, 1 - (np.arange(n) + 0.5) / n)
    (folder / "paint.png").write_bytes(encode_png(colours(U, V), bit_depth=8))
    (folder / "high.mtl").write_text("newmtl painted\nKd 1 1 1\nmap_Kd paint.png\n")
    high = flat_grid(9)
    lines = ["mtllib high.mtl", "usemtl painted"]
    lines += [f"v {x:.9f} {y:.9f} {z:.9f}" for x, y, z in high.vertices]
    lines += [f"vt {x:.9f} {y:.9f}" for x, y, _ in high.vertices]
    lines += ["f " + " ".join(f"{i}/{i}" for i in f) for f in np.asarray(high.faces) + 1]
    (folder / "high.obj").write_text("\n".join(lines) + "\n")
    return folder / "high.obj"


def psnr(a, b):
    return 10 * np.log10(1.0 / np.mean((a - b) ** 2))


def test_bc7_base_colour_psnr_and_srgb_format(tmp_path):
    result = meshbake.bake(textured_high(tmp_path), flat_grid(2), size=SIZE, samples=4, maps="base-color",
                           compress="bc", padding="fill")
    files = result.save(tmp_path / "out", stem="c")
    png, _ = read_png(files["base_color"])
    head, levels = dds_levels(files["base_color.dds"].read_bytes())
    assert head["dxgi"] == DXGI["BC7_UNORM_SRGB"] and head["mips"] == 7
    decoded = pillow_level(head, *levels[0])
    value = psnr(decoded[..., :3], png[..., :3])
    assert value >= 40.0, value
    assert result.report["maps"]["base_color"]["dds"] == "c_base_color.dds"


# --- padding fill: no mip level takes weight from the background ----------------------------------

def chart_bake(tmp_path, padding):
    """Base colour on a low whose one chart covers the middle of the map; background black, which no
    chart texel is (every channel of the texture is >= 0.2 sRGB)."""
    low = flat_grid(2, uv=0.3 + 0.4 * flat_grid(2).vertices[:, :2])
    result = meshbake.bake(textured_high(tmp_path), low, size=SIZE, samples=1, maps="base-color", compress="bc",
                           padding=padding)
    files = result.save(tmp_path / str(padding), stem="p")
    head, levels = dds_levels(files["base_color.dds"].read_bytes())
    return read_png(files["base_color"])[0], [pillow_level(head, *lv)[..., :3] for lv in levels if lv[0] >= 4]


def test_padding_fill_no_background_at_any_mip(tmp_path):
    png, mips = chart_bake(tmp_path, "fill")
    assert png[..., :3].min() >= 0.18  # every texel holds a chart's colour
    for k, level in enumerate(mips):  # 64 .. 4
        assert level.min() >= 0.17, (k, level.min())


def test_chart_aware_mips_even_with_finite_padding(tmp_path):
    png, mips = chart_bake(tmp_path, 2)
    data = png[..., :3].min(-1) > 0.1  # chart and padding texels; the rest is black background
    assert (~data).any()
    plain_dark = 0.0
    for k, level in enumerate(mips):
        touched = box(data.astype(float), k) > 0  # level texels whose footprint holds data
        assert level[touched].min() >= 0.17, k
        plain = box(png[..., :3], k)  # what a plain box of the PNG gives there: background mixed in
        plain_dark = max(plain_dark, 0.17 - plain[touched].min())
    assert plain_dark > 0.05  # the check above could fail


# --- Toksvig ----------------------------------------------------------------------------------------

THETA, R0 = np.radians(30.0), 0.4


def toksvig_truth(r, length):
    """Toksvig 2005: s' = ft s, ft = |N| / (|N| + s (1 - |N|)); alpha = r^2, s = 2/alpha^2 - 2."""
    alpha = r * r
    s = 2 / alpha ** 2 - 2
    s_new = s * length / (length + s * (1 - length))
    return np.sqrt(np.sqrt(2 / (s_new + 2)))


def bump_result(toksvig):
    """A synthetic result: the left half a per-texel checker of normals tilted +-30 deg about y (its
    mean is (0, 0, cos 30) from mip 1 on), the right half flat; roughness R0 everywhere."""
    from meshbake.baking.settings import BakeSettings

    y, x = np.mgrid[0:SIZE, 0:SIZE]
    sign = np.where((x + y) % 2 == 0, 1.0, -1.0)
    n = np.dstack([sign * np.sin(THETA), np.zeros_like(sign), np.full(sign.shape, np.cos(THETA))])
    n[:, SIZE // 2:] = (0, 0, 1)
    mr = np.zeros((SIZE, SIZE, 3))
    mr[..., 1], mr[..., 2] = R0, 0.25
    settings = BakeSettings(maps="normal,ao,metallic-roughness", compress="bc", toksvig=toksvig)
    maps = {"normal": n, "ao": np.full((SIZE, SIZE), 0.75), "metallic_roughness": mr}
    return SimpleNamespace(maps=maps, valid=np.ones((SIZE, SIZE), bool), settings=settings)


@pytest.mark.parametrize("toksvig", [True, False])
def test_toksvig_roughness_at_mip_4(toksvig):
    from meshbake.baking.compressed import textures

    files = textures(bump_result(toksvig), "baked")
    head, levels = dds_levels(files["orm"])
    assert head["dxgi"] == DXGI["BC7_UNORM"]
    level = pillow_level(head, *levels[4])  # 4 x 4: each texel averages 16 x 16
    rough = level[..., 1]
    bumpy, flat = rough[:, :2], rough[:, 2:]
    expected = toksvig_truth(R0, np.cos(THETA)) if toksvig else R0
    assert np.abs(bumpy / expected - 1).max() <= 0.05, (bumpy, expected)
    assert np.abs(flat - R0).max() <= 0.01
    assert np.abs(level[..., 0] - 0.75).max() <= 0.01  # occlusion untouched
    top = pillow_level(head, *levels[0])[..., 1]
    assert np.abs(top - R0).max() <= 0.01  # level 0 is the baked roughness
    if toksvig:
        assert expected > 1.5 * R0  # the widening is large: the test tells the two apart


# --- options and bad input --------------------------------------------------------------------------

def test_padding_option_values():
    from meshbake.baking.settings import BakeSettings

    assert BakeSettings(padding="fill").padding == "fill"
    assert BakeSettings(padding="7").padding == 7 and BakeSettings(padding=3).padding == 3
    for bad in ("wide", -1, 5000):
        with pytest.raises(UsageError, match="padding"):
            BakeSettings(padding=bad)


def test_compress_without_the_extra(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "etcpak", None)  # import etcpak now raises ImportError
    with pytest.raises(UsageError, match=r"pip install 'meshbake\[compress\]'"):
        meshbake.bake(flat_grid(3), flat_grid(2), size=16, maps="normal", compress="bc")
    low = tmp_path / "l.obj"
    g = flat_grid(2)
    low.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in g.vertices) + "".join(
        f"vt {x} {y}\n" for x, y, _ in g.vertices) + "".join(
        "f " + " ".join(f"{i}/{i}" for i in f) + "\n" for f in np.asarray(g.faces) + 1))
    out = tmp_path / "out"
    proc = run_cli("bake", low, low, "-o", out, "--compress", "bc", "-q")
    assert_one_line_error(proc, 2, "meshbake[compress]")
    assert not out.exists()


@pytest.mark.parametrize("args,needle", [(("--compress", "zip"), "compress"), (("--padding", "wide"), "padding")])
def test_bad_values_one_line_exit_2(tmp_path, args, needle):
    out = tmp_path / "out"
    proc = run_cli("bake", "a.obj", "b.obj", "-o", out, *args, "-q")
    assert proc.returncode == 2 and needle in proc.stderr and "Traceback" not in proc.stderr
    assert not out.exists()


def test_toksvig_without_compress_warns():
    result = meshbake.bake(heightfield_mesh(32), flat_grid(2), size=16, samples=1, maps="normal", toksvig=True)
    assert any("--toksvig" in w for w in result.report["warnings"])


def test_png_stays_the_default(tmp_path):
    result = meshbake.bake(heightfield_mesh(32), flat_grid(2), size=16, samples=1, maps="normal")
    files = result.save(tmp_path)
    assert not any(p.suffix == ".dds" for p in files.values()) and "compressed" not in result.report
    assert not list(tmp_path.glob("*.dds"))




def test_toksvig_on_a_smoothness_channel():
    """A Unity-style mask keeps smoothness (1 - roughness) in A: Toksvig works on 1 - A there."""
    from meshbake.baking.compressed import packed_levels
    from meshbake.mesh.mips import normal_mips

    result = bump_result(True)
    _, lengths = normal_mips(result.maps["normal"])
    mask = np.zeros((SIZE, SIZE, 4))
    mask[..., 3] = 1 - R0
    level = packed_levels(mask, None, lengths, channel=3, smoothness=True)[4]
    assert np.allclose(1 - level[:, :2, 3], toksvig_truth(R0, np.cos(THETA)), rtol=1e-3)
    assert np.allclose(level[:, 2:, 3], 1 - R0, atol=1e-6)


def test_process_pool_gives_the_bytes_of_one_call():
    """Bands encoded in worker processes join into the bytes of encoding the level in one piece."""
    import etcpak  # BC4 / BC5: the portable build

    from meshbake.io import bc
    rng = np.random.default_rng(3)
    rgba = rng.integers(0, 256, (2048, 1024, 4), dtype=np.uint8)  # 2M texels: the pool is used
    pooled = bc.compress_many([(rgba, "bc4"), (rgba[:64, :64].copy(), "bc5")], threads=2)
    assert pooled[0] == etcpak.compress_bc4(rgba.tobytes(), 1024, 2048)
    assert pooled[1] == etcpak.compress_bc5(rgba[:64, :64].tobytes(), 64, 64)


def test_small_levels_are_the_best_bc4_blocks():
    """Levels up to 32^2: each block's squared error is the least of all 65536 endpoint pairs (tried here,
    each texel at its nearest palette value, as D3D's palette), and never more than etcpak's."""
    import etcpak

    from meshbake.io import bc

    rng = np.random.default_rng(5)
    y, x = np.mgrid[0:8, 0:8]
    slope = np.clip(40 + 17 * x + 6 * y + rng.normal(0, 3, (8, 8)), 0, 255)  # steep: ~70 steps a block
    rgba = np.dstack([slope, 255 - slope ** 1.1 / 2, slope, np.full_like(slope, 255)]).astype(np.uint8)
    blocks = np.frombuffer(bc.compress(rgba, "bc5"), np.uint8).reshape(-1, 16)
    theirs = np.frombuffer(etcpak.compress_bc5(rgba.tobytes(), 8, 8), np.uint8).reshape(-1, 16)
    texels = rgba[..., :2].reshape(2, 4, 2, 4, 2).transpose(0, 2, 1, 3, 4).reshape(4, 16, 2)
    best = brute_force_bc4_errors(texels)
    for c in (0, 1):
        mine = ((decode_bc4(blocks[:, 8 * c:8 * c + 8]) * 255 - texels[..., c]) ** 2).sum(axis=1)
        etc = ((decode_bc4(theirs[:, 8 * c:8 * c + 8]) * 255 - texels[..., c]) ** 2).sum(axis=1)
        assert np.all(mine <= etc + 1e-6) and np.allclose(mine, best[..., c], rtol=1e-5), (mine, best[..., c])
    assert np.mean(mine) < np.mean(etc)  # etcpak's are not the best on such slopes


def brute_force_bc4_errors(texels: np.ndarray) -> np.ndarray:
    """(N, C) least squared error over every (r0, r1) of each block's 16 uint8 texels (N, 16, C)."""
    r0, r1 = (a.ravel().astype(np.float32)[:, None] for a in np.meshgrid(np.arange(256), np.arange(256)))
    i = np.arange(8, dtype=np.float32)[None, :]
    palette = np.where(r0 > r1, ((8 - i) * r0 + (i - 1) * r1) / 7, ((6 - i) * r0 + (i - 1) * r1) / 5)
    palette[:, 6:] = np.where(r0 > r1, palette[:, 6:], np.float32([0.0, 255.0]))
    palette[:, 0], palette[:, 1] = r0[:, 0], r1[:, 0]
    values, t = np.unique(texels, return_inverse=True)
    nearest = np.stack([((v - palette) ** 2).min(axis=1) for v in values.astype(np.float32)], axis=1)  # (pairs, values)
    t = t.reshape(texels.shape)
    return np.stack([nearest[:, t[..., c]].sum(axis=2).min(axis=0) for c in range(t.shape[2])], axis=1)


def test_the_cpus_simd_build_is_used():
    """etcpak's wheel ships SIMD builds that its own import misses on CPython > 3.7 (their file suffix):
    the one this CPU runs is used when its files are there."""
    import os

    archspec = pytest.importorskip("archspec.cpu")
    from meshbake.io import bc

    folder = os.path.dirname(pytest.importorskip("etcpak").__file__)
    features = archspec.host().features
    have = [t for t, needs in (("avx512", {"avx512bw", "avx512vl"}), ("avx2", {"avx2"}), ("sse41", {"sse4_1"}))
            if needs <= features and any(f.startswith(f"_etcpak_{t}.") for f in os.listdir(folder))]
    if not have:
        pytest.skip("no SIMD build of etcpak for this CPU")
    assert bc.build() == have[0]
    assert os.path.basename(bc.encoder_module().__file__).startswith(f"_etcpak_{have[0]}.")
    import subprocess

    code = "from meshbake.io import bc; print(bc.build(), bc.encoder_module().__name__)"
    env = dict(os.environ, MESHBAKE_ETCPAK_BUILD="portable")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout
    assert out.split() == ["portable", "etcpak"]  # the way back to etcpak's own choice


def test_srgb_levels_match_the_iec_transfer_function():
    from meshbake.baking.compressed import srgb_rgba

    x = np.random.default_rng(0).random((64, 64, 4)).astype(np.float32)
    c = x[..., :3].astype(np.float64)
    srgb = np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)
    out = srgb_rgba(x).astype(int)
    assert np.array_equal(out[..., :3], np.rint(srgb * 255))  # the PNG's codes, exactly
    assert np.array_equal(out[..., 3], np.rint(x[..., 3] * 255).astype(int))


def test_a_unity_mask_and_a_one_channel_pack_get_their_dds(tmp_path):
    """Packed textures other than the ORM are written as DDS too, named like their PNGs: Unity's mask
    (RGBA) as BC7, a one-channel spec as BC4; each decoded level 0 is its PNG."""
    for pack, key, dxgi in (("unity-mask", "mask", "BC7_UNORM"), ("r=ao", "pack", "BC4_UNORM")):
        result = meshbake.bake(heightfield_mesh(24), flat_grid(2), size=SIZE, samples=1, maps="normal,ao",
                               ao_rays=8, compress="bc", padding="fill", pack=pack)
        files = result.save(tmp_path / key, stem="m")
        png, _ = read_png(files[key])
        head, levels = dds_levels(files[f"{key}.dds"].read_bytes())
        assert files[f"{key}.dds"].name == f"m_{key}.dds" and head["dxgi"] == DXGI[dxgi] and head["mips"] == 7
        w, h, data = levels[0]
        got = pillow_level(head, w, h, data) if dxgi == "BC7_UNORM" else decode_level(w, h, data, head["dxgi"])
        want = png if png.ndim == got.ndim else png[..., 0]
        assert np.abs(got - want).mean() < 2 / 255, (key, np.abs(got - want).mean())
