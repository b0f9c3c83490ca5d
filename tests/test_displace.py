"""CPU displacement: exact bilinear sampling, no cracks, and the bake -> displace closed loop."""

import numpy as np
import pytest
import trimesh
from analytic import flat_grid
from helpers import assert_one_line_error, run_cli

import meshbake
from meshbake.io.png import write_png

W, H = 64, 48


def ramp_png(path):
    u = (np.arange(W) + 0.5) / W
    v = 1.0 - (np.arange(H) + 0.5) / H
    U, V = np.meshgrid(u, v)
    write_png(path, 0.2 + 0.3 * U + 0.4 * V, bit_depth=16)
    return path


def test_linear_ramp_is_reproduced_exactly(tmp_path):
    out = meshbake.displace(flat_grid(5), ramp_png(tmp_path / "ramp.png"), scale=1.0, midlevel=0.0, subdivisions=3)
    uv = out.visual.uv
    inside = (uv[:, 0] >= 0.5 / W) & (uv[:, 0] <= 1 - 0.5 / W) & (uv[:, 1] >= 0.5 / H) & (uv[:, 1] <= 1 - 0.5 / H)
    assert inside.mean() > 0.8
    expected = 0.2 + 0.3 * uv[:, 0] + 0.4 * uv[:, 1]
    assert np.abs(out.vertices[inside, 2] - expected[inside]).max() < 1.0 / 65535
    assert np.allclose(out.vertices[:, :2], np.column_stack([uv[:, 0], uv[:, 1]]))  # moved along +z only


def test_zero_height_displaces_nothing():
    ico = trimesh.creation.icosphere(subdivisions=1)
    low = meshbake.unwrap(meshbake.load_mesh(ico), size=(64, 64))
    out = meshbake.displace(low, np.full((16, 16), 0.5), subdivisions=2)  # midlevel 0.5
    sub = meshbake.displace(low, np.full((16, 16), 0.5), subdivisions=2, scale=0.0)
    assert np.array_equal(out.vertices, sub.vertices)
    # Midpoint subdivision keeps every vertex on the original facets.
    closest, dist, _ = trimesh.proximity.closest_point(trimesh.Trimesh(low.vertices, low.faces), out.vertices)
    assert dist.max() < 1e-12


def bumpy(d, amp):
    return amp * np.sin(3 * d[:, 0] + 1) * np.sin(4 * d[:, 1]) * np.sin(3.5 * d[:, 2] + 0.5)


def test_bake_then_displace_closes_the_loop(tmp_path):
    amp = 0.04
    ico = trimesh.creation.icosphere(subdivisions=6)
    high = trimesh.Trimesh(ico.vertices * (1 + bumpy(ico.vertices, amp))[:, None], ico.faces, process=False)
    low = trimesh.Trimesh(*(lambda s: (s.vertices, s.faces))(trimesh.creation.icosphere(subdivisions=2)),
                          process=False)
    result = meshbake.bake(high, low, size=1024, samples=4, maps=("height",))
    files = result.save(tmp_path, stem="ball")
    out = meshbake.displace(result.low, files["height"], subdivisions=3)
    assert len(out.faces) == 320 * 64
    assert trimesh.Trimesh(out.vertices, out.faces, process=True).is_watertight
    sample = np.random.default_rng(0).choice(len(out.vertices), 4000, replace=False)
    _, dist, _ = trimesh.proximity.closest_point(high, out.vertices[sample])
    assert dist.mean() < 0.005 * amp and np.percentile(dist, 99) < 0.02 * amp


def test_seams_do_not_crack(tmp_path):
    # Noise height map: charts disagree at seams, yet shared positions move together.
    ico = trimesh.creation.icosphere(subdivisions=2)
    low = meshbake.unwrap(meshbake.load_mesh(ico), size=(128, 128))
    noise = np.random.default_rng(3).random((128, 128))
    out = meshbake.displace(low, noise, scale=0.1, subdivisions=2)
    welded = trimesh.Trimesh(out.vertices, out.faces, process=True)
    assert welded.is_watertight
    assert np.ptp(np.linalg.norm(out.vertices, axis=1)) > 0.01  # it did move


def test_loop_scheme_smooths_and_shrinks():
    ico = trimesh.creation.icosphere(subdivisions=1)
    low = meshbake.unwrap(meshbake.load_mesh(ico), size=(64, 64))
    mid = meshbake.displace(low, np.full((8, 8), 0.5), subdivisions=2, scheme="midpoint")
    loop = meshbake.displace(low, np.full((8, 8), 0.5), subdivisions=2, scheme="loop")
    r_mid, r_loop = np.linalg.norm(mid.vertices, axis=1), np.linalg.norm(loop.vertices, axis=1)
    assert r_loop.max() < 1.0 - 1e-3 and np.ptp(r_loop) < np.ptp(r_mid)
    assert trimesh.Trimesh(loop.vertices, loop.faces, process=True).is_watertight


def test_baked_range_is_used(tmp_path):
    u = np.full((8, 8), 1.0)
    write_png(tmp_path / "h.png", u, bit_depth=16, text={"meshbake:height_min": "-0.5", "meshbake:height_max": "0.25"})
    out = meshbake.displace(flat_grid(3), tmp_path / "h.png")
    assert np.allclose(out.vertices[:, 2], 0.25)
    out = meshbake.displace(flat_grid(3), tmp_path / "h.png", scale=2.0)  # a flag overrides the range
    assert np.allclose(out.vertices[:, 2], 1.0)


@pytest.mark.parametrize("suffix", [".ply", ".glb", ".obj"])
def test_cli_writes_formats(tmp_path, suffix):
    flat_grid(4).export(tmp_path / "plate.obj")
    proc = run_cli("displace", tmp_path / "plate.obj", "--height-map", ramp_png(tmp_path / "r.png"), "-o",
                   tmp_path / f"out{suffix}", "--subdivisions", "2", "--midlevel", "0")
    assert proc.returncode == 0, proc.stderr
    back = trimesh.load(tmp_path / f"out{suffix}", force="mesh", process=False)
    assert len(back.faces) == 18 * 16
    # The plate's UVs are its (x, y), so each vertex rises by the ramp at its own (x, y); a flipped or
    # transposed ramp is off by up to 0.4. Edges within half a texel are clamped to the edge texel.
    x, y, z = back.vertices.T
    inside = (x >= 0.5 / W) & (x <= 1 - 0.5 / W) & (y >= 0.5 / H) & (y <= 1 - 0.5 / H)
    assert inside.mean() > 0.5
    assert np.abs(z[inside] - (0.2 + 0.3 * x[inside] + 0.4 * y[inside])).max() < 1e-4
    assert np.abs(z - (0.2 + 0.3 * x + 0.4 * y)).max() < 0.4 / H + 1e-4


def test_cli_bad_inputs(tmp_path):
    flat_grid(3).export(tmp_path / "plate.obj")
    trimesh.creation.icosphere(subdivisions=1).export(tmp_path / "ball.ply")
    (tmp_path / "bad.png").write_bytes(b"\x89PNG broken")
    ramp = ramp_png(tmp_path / "r.png")
    assert_one_line_error(run_cli("displace", tmp_path / "plate.obj", "--height-map", tmp_path / "bad.png", "-o",
                                  tmp_path / "o.ply"), 1, "bad.png")
    assert_one_line_error(run_cli("displace", tmp_path / "ball.ply", "--height-map", ramp, "-o", tmp_path / "o.ply"),
                          1, "ball.ply", "no UVs", "meshbake bake")
    assert_one_line_error(run_cli("displace", tmp_path / "plate.obj", "--height-map", ramp, "-o", tmp_path / "o.ply",
                                  "--subdivisions", "14"), 2, "GiB")
    assert_one_line_error(run_cli("displace", tmp_path / "plate.obj", "--height-map", ramp, "-o", tmp_path / "o.ply",
                                  "--scale", "inf"), 2, "scale")
    assert not (tmp_path / "o.ply").exists()


def test_cli_height_map_flag_as_in_preview(tmp_path):
    flat_grid(3).export(tmp_path / "plate.obj")
    ramp = ramp_png(tmp_path / "r.png")
    assert_one_line_error(run_cli("displace", tmp_path / "plate.obj", "-o", tmp_path / "o.ply"), 2, "--height-map")
    old = run_cli("displace", tmp_path / "plate.obj", "--height", ramp, "-o", tmp_path / "old.ply", "--midlevel", "0")
    new = run_cli("displace", tmp_path / "plate.obj", "--height-map", ramp, "-o", tmp_path / "new.ply",
                  "--midlevel", "0")
    assert old.returncode == new.returncode == 0, old.stderr + new.stderr
    assert (tmp_path / "old.ply").read_bytes() == (tmp_path / "new.ply").read_bytes()  # 0.2's --height still works
    assert "--height " not in run_cli("displace", "--help").stdout.replace("--height-map", "")
