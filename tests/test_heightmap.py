"""height2normal against analytic heightfields; normal2height round trip."""

import numpy as np
import pytest
from analytic import angle_deg, decode_rgb, unit
from helpers import assert_one_line_error, run_cli

import meshbake
from meshbake.io.png import read_png, write_png

W = H = 512
RANGE = 0.15  # object units spanned by height values 0..1 over a 1 x 1 map


def field(u, v):
    """Smooth height in [0, 1] and its exact derivatives in u and v."""
    h = 0.5 + 0.35 * np.sin(2 * np.pi * 1.3 * u + 0.4) * np.cos(2 * np.pi * 0.8 * v) + 0.1 * (u - 0.5)
    hu = 0.35 * 2 * np.pi * 1.3 * np.cos(2 * np.pi * 1.3 * u + 0.4) * np.cos(2 * np.pi * 0.8 * v) + 0.1
    hv = -0.35 * 2 * np.pi * 0.8 * np.sin(2 * np.pi * 1.3 * u + 0.4) * np.sin(2 * np.pi * 0.8 * v)
    return h, hu, hv


def grids():
    u = (np.arange(W) + 0.5) / W
    v = 1.0 - (np.arange(H) + 0.5) / H
    return np.meshgrid(u, v)


def truth():
    U, V = grids()
    _, hu, hv = field(U, V)
    return unit(np.dstack([-RANGE * hu, -RANGE * hv, np.ones_like(U)]))


def test_central_difference_16bit_cli(tmp_path):
    U, V = grids()
    write_png(tmp_path / "h.png", field(U, V)[0], bit_depth=16)
    proc = run_cli("height2normal", tmp_path / "h.png", "-o", tmp_path / "n.png", "--strength", RANGE * W / 2,
                   "--bit-depth", "16")
    assert proc.returncode == 0, proc.stderr
    rgb, info = read_png(tmp_path / "n.png")
    assert info["bit_depth"] == 16
    err = angle_deg(decode_rgb(rgb), truth())[1:-1, 1:-1]  # the clamped edge is one-sided
    assert err.mean() < 0.05 and np.percentile(err, 99) < 0.1


def test_forward_difference_would_fail():
    # The test above discriminates: a one-texel forward difference misses it.
    U, V = grids()
    h = field(U, V)[0]
    a = RANGE * W
    fwd = unit(np.dstack([-a * (np.roll(h, -1, 1) - h), -a * (np.roll(h, 1, 0) - h), np.ones_like(h)]))
    err = angle_deg(fwd, truth())[2:-2, 2:-2]
    assert err.mean() > 0.05


def test_8bit_output_is_rounded_and_would_fail_the_16bit_bound(tmp_path):
    # The default --bit-depth 8: each channel is within half a step (1/255 in [-1, 1]) of the truth, so the
    # angle is within sqrt(3)/255 rad; that is coarser than the 16-bit test allows, so that test discriminates.
    U, V = grids()
    write_png(tmp_path / "h.png", field(U, V)[0], bit_depth=16)
    proc = run_cli("height2normal", tmp_path / "h.png", "-o", tmp_path / "n.png", "--strength", RANGE * W / 2)
    assert proc.returncode == 0, proc.stderr
    rgb, info = read_png(tmp_path / "n.png")
    assert info["bit_depth"] == 8
    err = angle_deg(decode_rgb(rgb), truth())[1:-1, 1:-1]
    assert err.max() < np.degrees(np.sqrt(3) / 255)
    assert err.mean() > 0.05


def test_8bit_height_input_is_read_as_k_over_255(tmp_path):
    # The central difference of the quantised heights, written out here from the formula.
    U, V = grids()
    q = np.round(field(U, V)[0] * 255) / 255
    write_png(tmp_path / "h.png", q, bit_depth=8)
    a = RANGE * W / 2
    proc = run_cli("height2normal", tmp_path / "h.png", "-o", tmp_path / "n.png", "--strength", a, "--bit-depth",
                   "16")
    assert proc.returncode == 0, proc.stderr
    rgb, _ = read_png(tmp_path / "n.png")
    sx = a * (q[1:-1, 2:] - q[1:-1, :-2])
    sy = a * (q[:-2, 1:-1] - q[2:, 1:-1])  # row 0 is the top: the texel above is the row before
    expected = unit(np.dstack([-sx, -sy, np.ones_like(sx)]))
    assert angle_deg(decode_rgb(rgb)[1:-1, 1:-1], expected).max() < 0.01


@pytest.mark.parametrize("name", ["sobel", "scharr"])
def test_sobel_and_scharr_agree_with_central(name):
    U, V = grids()
    h = field(U, V)[0]
    central = meshbake.height_to_normal(h, strength=RANGE * W / 2)
    other = meshbake.height_to_normal(h, strength=RANGE * W / 2, filter=name)
    assert angle_deg(other, central)[2:-2, 2:-2].max() < 0.1
    assert angle_deg(other, truth())[2:-2, 2:-2].mean() < 0.05


def test_wrap_matches_periodic_truth_at_the_edges():
    u = (np.arange(W) + 0.5) / W
    U, V = np.meshgrid(u, 1 - u)
    h = 0.5 + 0.4 * np.sin(2 * np.pi * U) * np.cos(4 * np.pi * V)
    hu = 0.4 * 2 * np.pi * np.cos(2 * np.pi * U) * np.cos(4 * np.pi * V)
    hv = -0.4 * 4 * np.pi * np.sin(2 * np.pi * U) * np.sin(4 * np.pi * V)
    t = unit(np.dstack([-RANGE * hu, -RANGE * hv, np.ones_like(U)]))
    n = meshbake.height_to_normal(h, strength=RANGE * W / 2, wrap=True)
    assert angle_deg(n, t).max() < 0.05  # edges included
    clamped = meshbake.height_to_normal(h, strength=RANGE * W / 2)
    assert angle_deg(clamped, t)[:, 0].max() > 1.0  # clamping the edge is visibly different


def test_directx_flips_green_only():
    h = np.random.default_rng(1).random((32, 40))
    gl = meshbake.height_to_normal(h, strength=3)
    dx = meshbake.height_to_normal(h, strength=3, convention="directx")
    assert np.allclose(gl[..., [0, 2]], dx[..., [0, 2]]) and np.allclose(gl[..., 1], -dx[..., 1])


def test_orientation_row_up_is_plus_v():
    # Height rising toward the top of the image (row 0) tilts the normal toward -v (green < 0.5).
    h = np.linspace(1, 0, 16)[:, None] * np.ones((16, 16))
    n = meshbake.height_to_normal(h, strength=2)
    assert (n[..., 1] < 0).all() and np.allclose(n[..., 0], 0)


def test_rgb_input_is_read_as_rec709_luminance(tmp_path):
    # Channels that differ, with Rec. 709 luminance 0.2126 R + 0.7152 G + 0.0722 B equal to the field:
    # red alone, green alone or the plain mean would each be a different height map.
    U, V = grids()
    h = field(U, V)[0]
    e = 0.08 * np.sin(2 * np.pi * 5 * U) * np.cos(2 * np.pi * 3 * V)
    rgb = np.dstack([h + e, h - 0.2126 / 0.7152 * e + 0.0722 / 0.7152 * e, h - e])
    write_png(tmp_path / "c.png", rgb, bit_depth=16)
    proc = run_cli("height2normal", tmp_path / "c.png", "-o", tmp_path / "n.png", "--strength", RANGE * W / 2,
                   "--bit-depth", "16")
    assert proc.returncode == 0, proc.stderr
    assert "c.png: colour height map converted to luminance" in proc.stderr
    n, _ = read_png(tmp_path / "n.png")
    err = angle_deg(decode_rgb(n), truth())[1:-1, 1:-1]
    assert err.mean() < 0.05 and np.percentile(err, 99) < 0.1


def test_bad_height_files(tmp_path):
    (tmp_path / "bad.png").write_bytes(b"not a png at all")
    assert_one_line_error(run_cli("height2normal", tmp_path / "bad.png", "-o", tmp_path / "n.png"), 1, "bad.png")
    assert_one_line_error(run_cli("height2normal", tmp_path / "none.png", "-o", tmp_path / "n.png"), 1,
                          "no such file")
    assert not (tmp_path / "n.png").exists()


def test_normal_to_height_round_trip():
    U, V = grids()
    h = field(U, V)[0]
    back = meshbake.normal_to_height(meshbake.height_to_normal(h, strength=1.0))
    assert np.abs((h - h.mean()) - back).max() < 1e-4
