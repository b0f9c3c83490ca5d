"""UDIM tiles (meshbake.mesh.udim): a sphere whose UVs cover tiles 1001, 1002, 1011 and 1012.

Ground truth: the high is a fine sphere with exact radial normals; each tile's map is decoded
through the written GLB's own tangents (tests/analytic.py, not meshbake's rasteriser).
"""

import numpy as np
import pytest
import trimesh
from analytic import angle_deg, decode_rgb, decode_tangent_space, glb_texel_frames, smooth_sphere, unit

import meshbake
from meshbake.core.errors import InputError, UsageError
from meshbake.io.gltf import read_glb
from meshbake.io.png import read_png
from meshbake.mesh.udim import plan_tiles, tile_path, tiled_files

SIZE = 64
LAT = 75.0  # the low is the band of the sphere between -LAT and +LAT degrees


def tiled_sphere(n_lon=24, n_lat=10):
    """A latitude-longitude band of the unit sphere: u = longitude / 180 deg in [0, 2],
    v = (latitude + LAT) / LAT in [0, 2]: a quarter of the band in each of four tiles."""
    lon = np.linspace(0.0, 2 * np.pi, n_lon + 1)
    lat = np.radians(np.linspace(-LAT, LAT, n_lat + 1))
    LON, LATG = np.meshgrid(lon, lat)
    V = np.column_stack([(np.cos(LATG) * np.cos(LON)).ravel(), (np.cos(LATG) * np.sin(LON)).ravel(),
                         np.sin(LATG).ravel()])
    UV = np.column_stack([(LON / np.pi).ravel(), ((np.degrees(LATG) + LAT) / LAT).ravel()])
    w = n_lon + 1
    i = np.arange(n_lat)[:, None] * w + np.arange(n_lon)[None, :]
    a, b, c, d = i.ravel(), i.ravel() + 1, i.ravel() + w + 1, i.ravel() + w
    faces = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    return trimesh.Trimesh(V, faces, visual=trimesh.visual.TextureVisuals(uv=UV), process=False)


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    out = tmp_path_factory.mktemp("udim")
    r = meshbake.bake(smooth_sphere(5), tiled_sphere(), size=SIZE, maps=("normal",), padding=4, udim="on")
    return r, r.save(out, "sphere"), out


def test_plan_tiles():
    low = tiled_sphere()
    assert plan_tiles(low.visual.uv, low.faces, "on")[0] == [1001, 1002, 1011, 1012]
    # auto: the band is one chart across the tile borders, so its UVs may as well repeat: one map
    tiles, notes = plan_tiles(low.visual.uv, low.faces)
    assert tiles == [] and "across a tile border" in notes[0] and "--udim on" in notes[0]
    assert plan_tiles(low.visual.uv, low.faces, "off")[0] == []
    assert plan_tiles(low.visual.uv / 2, low.faces)[0] == []  # inside [0, 1]: one map
    uv = low.visual.uv + [0.04, 0]  # every vertical tile border crossed mid-face
    assert "straddle" in plan_tiles(uv, low.faces, "on")[1][0]


def test_one_map_per_tile_decodes_to_the_sphere(baked):
    r, files, out = baked
    assert r.report["udim"]["tiles"] == [1001, 1002, 1011, 1012]
    assert any("tile 1001 only" in w for w in r.report["warnings"])
    assert sorted(tiled_files(out / "sphere_normal.png")) == [1001, 1002, 1011, 1012]
    assert not (out / "sphere_normal.png").exists()
    glb = read_glb(files["glb"])
    for tile in (1001, 1002, 1011, 1012):
        k, j = (tile - 1001) % 10, (tile - 1001) // 10
        shifted = dict(glb, TEXCOORD_0=glb["TEXCOORD_0"] + np.array([-k, j], np.float32))  # t runs down
        rows, cols, P, N, T, w = glb_texel_frames(shifted, SIZE, SIZE)
        ts, _ = read_png(tile_path(out / "sphere_normal.png", tile))
        err = angle_deg(decode_tangent_space(decode_rgb(ts[rows, cols]), N, T, w), unit(P))
        assert len(err) > 0.5 * SIZE * SIZE and err.mean() < 0.5, (tile, err.mean())
        # tile borders: the outermost texel columns and rows are baked like the rest (no seam)
        edge = (cols == 0) | (cols == SIZE - 1) | (rows == 0) | (rows == SIZE - 1)
        assert edge.sum() > SIZE and err[edge].mean() < 1.0, (tile, err[edge].mean())


def test_tiles_beyond_1999_and_memory(monkeypatch):
    low = tiled_sphere()
    far = trimesh.Trimesh(low.vertices, low.faces, visual=trimesh.visual.TextureVisuals(
        uv=low.visual.uv + [0, 99]), process=False)
    with pytest.raises(InputError, match="beyond tile 1999"):
        meshbake.bake(smooth_sphere(2), far, size=SIZE, maps=("normal",), udim="on")
    from meshbake.baking.budget import estimate_bytes
    from meshbake.baking.settings import make_settings
    from meshbake.core import memory

    settings = make_settings(size=4096, maps=("normal",))
    # room for one 4096^2 map set, not for four tiles of finished maps
    monkeypatch.setattr(memory, "available_bytes", lambda: int(estimate_bytes(settings) / 0.9) + (300 << 20))
    with pytest.raises(UsageError, match=r"4 UDIM tiles \(1001\.\.1012\) at 4096x4096"):
        meshbake.bake(smooth_sphere(2), low, size=4096, maps=("normal",), udim="on")


def test_displace_reads_the_tiles_back(tmp_path):
    """Height baked per tile, displaced per tile: the low's vertices land on the high (an off-centre sphere)."""
    centre = np.array([0.03, 0.0, 0.02])
    high = smooth_sphere(5, radius=1.05)
    high = trimesh.Trimesh(high.vertices + centre, high.faces, vertex_normals=high.vertex_normals, process=False)
    low = tiled_sphere()
    r = meshbake.bake(high, low, size=SIZE, maps=("height",), padding=4, udim="on")
    r.save(tmp_path, "s")
    assert sorted(tiled_files(tmp_path / "s_height.png")) == [1001, 1002, 1011, 1012]
    for name in ("s_height.png", "s_height.<UDIM>.png", "s_height.1002.png"):
        out = meshbake.displace(low, tmp_path / name)
        radius = np.linalg.norm(np.asarray(out.vertices) - centre, axis=1)
        assert np.abs(radius - 1.05).max() < 5e-3, name  # tile 1001 read everywhere: 0.07
    with pytest.raises(InputError, match="no UDIM tiles"):
        meshbake.displace(low, tmp_path / "t_height.<UDIM>.png")


def test_preview_draws_the_tiles_as_one_mosaic(baked):
    from meshbake.preview.scene import prepare

    r, files, out = baked
    low = tiled_sphere()
    scene = prepare(low, normal_map=out / "sphere_normal.<UDIM>.png", frames=False)
    m = scene.normal_map
    assert m.tiles == (2, 2) and m.data.shape == (2 * SIZE, 2 * SIZE, 3)
    uv = np.asarray(low.visual.uv)
    inside = (np.abs(uv - np.round(uv)) > 0.05).all(axis=1)  # away from tile borders
    for tile in (1001, 1002, 1011, 1012):
        k, j = (tile - 1001) % 10, (tile - 1001) // 10
        sel = inside & (np.floor(uv[:, 0]) == k) & (np.floor(uv[:, 1]) == j)
        img, _ = read_png(tile_path(out / "sphere_normal.png", tile))
        local = uv[sel] - [k, j]
        tr, tc = ((1 - local[:, 1]) * SIZE).astype(int), (local[:, 0] * SIZE).astype(int)
        mr, mc = ((1 - scene.uv[sel, 1]) * 2 * SIZE).astype(int), (scene.uv[sel, 0] * 2 * SIZE).astype(int)
        assert sel.sum() > 5 and np.allclose(m.data[mr, mc], img[tr, tc])


def test_cli_udim_names_and_off(tmp_path):
    from helpers import run_cli

    low = tiled_sphere()
    low.export(tmp_path / "ball_low.obj")
    smooth_sphere(3).export(tmp_path / "ball_high.ply")
    args = ("bake", tmp_path / "ball_high.ply", tmp_path / "ball_low.obj", "--size", 32, "--maps", "normal")
    proc = run_cli(*args, "-o", tmp_path / "tiles", "--udim", "on")
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in (tmp_path / "tiles").glob("ball_normal*.png")) == \
        [f"ball_normal.{t}.png" for t in (1001, 1002, 1011, 1012)]
    proc = run_cli(*args, "-o", tmp_path / "plain", "--udim", "off")
    assert proc.returncode == 0, proc.stderr
    assert [p.name for p in (tmp_path / "plain").glob("ball_normal*.png")] == ["ball_normal.png"]
