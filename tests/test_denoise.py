"""Chart-aware denoising (--denoise, meshbake.baking.denoise) against ground truth meshbake does not make.

- AO on a floor beside a wall: 1 - Lambert's polygon form factor (tests/test_maps_raytraced.py).
- Bent normals there: the mean open direction by quadrature (same module); denoised they stay unit.
- Two charts side by side in UV, one fully enclosed (AO exactly 0), one open (AO exactly 1):
  denoising must leave each at its value (a chart never sees another).
- A pitted heightfield (deep Gaussian pits): a 1024-ray bake without denoising is the reference;
  the denoised default keeps its detail (Laplacian correlation over the chart's interior).
- A piece of a real scan (tests/data/koala_piece.obj: the koala, decimated and unwrapped by
  tools/make_scan_piece.py), AO of it onto itself: a 512-ray bake without denoising is the
  reference; the denoised default meets thresholds on mean / p99 error and on detail (Laplacian
  correlation over the chart interiors) that the same rays undenoised or blurred instead fail.
- Without pyoidn (``sys.modules["pyoidn"] = None``): auto is a silent no-op, on a one-line error.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
from analytic import flat_grid, quantise
from figures import chart_interiors, errors, laplacian_correlation
from test_maps_raytraced import WALL, bent_truth, form_factor, mesh, texel_points

import meshbake
from meshbake.baking import denoise
from meshbake.core.errors import UsageError

needs_oidn = pytest.mark.skipif(not denoise.available(), reason="needs pyoidn (meshbake[denoise])")


@pytest.fixture(scope="module")
def wall():
    low = flat_grid(2)
    return trimesh.util.concatenate([mesh(low.vertices, low.faces), mesh(WALL, [[0, 1, 2], [0, 2, 3]])]), low


@pytest.fixture
def no_oidn(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyoidn", None)  # import pyoidn -> ImportError


@needs_oidn
@pytest.mark.parametrize("samples", [1, 4])
def test_denoised_ao_at_the_default_rays_matches_the_closed_form(wall, samples):
    high, low = wall
    size = 64
    r = meshbake.bake(high, low, size=size, samples=samples, maps=["ao"], ray_distance=0.1, padding=0)
    full = size * size * denoise.DENOISED_AO_RAYS  # the wall is in sight of (nearly) every texel
    assert 0.99 * full <= r.report["map_rays"]["ao"] <= full
    assert set(r.report["denoise"]) == {"ao"} and r.report["denoise"]["ao"] > 0
    assert r.report["timings_s"]["denoise"] > 0
    truth = 1.0 - form_factor(texel_points(size), WALL).reshape(size, size)
    err = np.abs(quantise(r.maps["ao"], 8) - truth)
    assert err.mean() <= 0.005 and np.quantile(err, 0.99) <= 0.015, (err.mean(), np.quantile(err, 0.99))
    raw = meshbake.bake(high, low, size=size, samples=samples, maps=["ao"], ray_distance=0.1, padding=0,
                        denoise="off")
    raw_err = np.abs(quantise(raw.maps["ao"], 8) - truth)
    assert raw_err.mean() > 2 * err.mean()  # the same rays, not denoised: the filter did the work
    assert raw.report["denoise"] == {}


def two_charts():
    """Low: two unit quads apart in 3D, side by side in UV (u in [0.02, 0.48] and [0.52, 0.98]);
    high: the same quads, the first shut in a box (every AO ray meets it: AO 0), the second open (AO 1)."""
    a, b = flat_grid(2), flat_grid(2)
    b.vertices[:, 0] += 10.0
    uv = np.asarray(a.visual.uv)
    left = np.column_stack([0.02 + 0.46 * uv[:, 0], 0.05 + 0.9 * uv[:, 1]])
    right = left + [0.5, 0.0]
    verts = np.vstack([a.vertices, b.vertices])
    faces = np.vstack([a.faces, b.faces + 4])
    low = trimesh.Trimesh(verts, faces, process=False, visual=trimesh.visual.TextureVisuals(uv=np.vstack([left, right])))
    box = trimesh.creation.box(extents=(2, 2, 2), transform=trimesh.transformations.translation_matrix((0.5, 0.5, 0)))
    high = trimesh.util.concatenate([mesh(verts, faces), box])  # the box seen from inside: back faces occlude
    return high, low


def test_charts_are_uv_components_joined_in_3d():
    high, low = two_charts()
    chart = denoise.face_charts(low.visual.uv, low.faces, low.vertices)
    assert len(set(chart[:2])) == 1 and len(set(chart[2:])) == 1 and chart[0] != chart[2]
    # one quad with its second triangle's corners duplicated but at the same UVs and positions: one chart
    q = flat_grid(2)
    v, f, uv = np.vstack([q.vertices, q.vertices]), q.faces.copy(), np.vstack([q.visual.uv, q.visual.uv])
    f[1] += 4
    assert len(set(denoise.face_charts(uv, f, v))) == 1
    uv[4:, 0] += 0.5  # a UV seam: two charts
    assert len(set(denoise.face_charts(uv, f, v))) == 2


@needs_oidn
def test_no_chart_takes_values_from_another():
    high, low = two_charts()
    size = 64
    r = meshbake.bake(high, low, size=size, samples=1, maps=["ao"], ray_distance=0.1, padding=4, ao_rays=32, ao_distance=3.0,
                      denoise="on")
    assert set(r.report["denoise"]) == {"ao"}
    u = (np.arange(size) + 0.5) / size
    v = 1.0 - u
    U, V = np.meshgrid(u, v)
    inside = (V > 0.05) & (V < 0.95)
    left, right = inside & (U > 0.02) & (U < 0.48), inside & (U > 0.52) & (U < 0.98)
    ao = r.maps["ao"]
    assert np.abs(ao[left]).max() <= 0.01 and np.abs(ao[right] - 1.0).max() <= 0.01, \
        (np.abs(ao[left]).max(), np.abs(1 - ao[right]).max())
    # the same map filtered as one image does bleed across the gap: the test can fail
    raw = meshbake.bake(high, low, size=size, samples=1, maps=["ao"], ray_distance=0.1, padding=4, ao_rays=32, ao_distance=3.0,
                        denoise="off").maps["ao"]
    whole = denoise._filter(np.repeat(raw[..., None], 3, axis=-1).astype(np.float32)).mean(axis=-1)
    assert max(np.abs(whole[left]).max(), np.abs(whole[right] - 1.0).max()) > 0.01


@needs_oidn
def test_texels_that_stand_out_beyond_the_noise_keep_their_value():
    # a smooth chart with isolated texels 0.25 darker (at a chart's edge a sample's normal can face the
    # next face: the reference has them too), plus noise of the AO's shape: the filter alone smooths the
    # dark texels away into their neighbours; denoised, they keep their value and the rest loses noise
    rng = np.random.default_rng(5)
    size, lo, hi = 64, 8, 56
    y, x = np.mgrid[0:size, 0:size] / size
    truth = 0.55 + 0.25 * np.sin(3 * x + 2 * y)
    hit = np.zeros((size, size), bool)
    hit[lo:hi, lo:hi] = True
    dark = np.zeros_like(hit)
    dark[lo, lo + 3:hi:7] = dark[lo + 3:hi:7, hi - 1] = dark[lo + 10:hi - 5:9, lo + 12:hi - 5:11] = True
    truth[dark] -= 0.25
    noisy = (truth + 0.02 * np.sqrt(truth * (1 - truth)) / 0.5 * rng.standard_normal(truth.shape)).astype(np.float32)
    maps = {"ao": np.where(hit, noisy, 1.0).astype(np.float32)}
    denoise.denoise_maps(maps, np.where(hit, 0, -1), hit, ["ao"])
    err, noise = np.abs(maps["ao"] - truth), np.abs(noisy - truth)
    assert err[dark].max() <= 0.06, err[dark].max()
    assert err[hit & ~dark].mean() <= 0.75 * noise[hit & ~dark].mean(), (err[hit & ~dark].mean(), noise[hit].mean())


@needs_oidn
def test_denoised_bent_normals_are_unit_and_close_to_quadrature(wall):
    high, low = wall
    size = 32
    r = meshbake.bake(high, low, size=size, samples=1, maps=["bent_normal"], ray_distance=0.1, padding=0,
                      denoise="on")
    assert set(r.report["denoise"]) == {"bent_normal"}
    bent = r.maps["bent_normal"].reshape(-1, 3)
    np.testing.assert_allclose(np.linalg.norm(bent, axis=1), 1.0, atol=1e-5)
    truth = bent_truth(texel_points(size), n=96)
    angle = np.degrees(np.arccos(np.clip((bent * truth).sum(axis=1), -1.0, 1.0)))
    assert angle.mean() <= 1.0 and np.quantile(angle, 0.99) <= 4.0, (angle.mean(), np.quantile(angle, 0.99))


def pitted(n=128, seed=3):
    """The unit square with 14 deep Gaussian pits and a fine ripple, as a height field (z <= 0)."""
    rng = np.random.default_rng(seed)
    x = np.linspace(0, 1, n + 1)
    X, Y = np.meshgrid(x, x)
    z = 0.02 * np.sin(40 * X) * np.sin(37 * Y)
    for cx, cy, r, d in zip(*rng.uniform([[0.1], [0.1], [0.03], [0.08]], [[0.9], [0.9], [0.09], [0.25]], (4, 14))):
        z -= d * np.exp(-((X - cx) ** 2 + (Y - cy) ** 2) / (2 * r * r))
    i = (np.arange(n)[:, None] * (n + 1) + np.arange(n)[None, :]).ravel()
    f = np.vstack([np.column_stack([i, i + 1, i + n + 2]), np.column_stack([i, i + n + 2, i + n + 1])])
    return trimesh.Trimesh(np.column_stack([X.ravel(), Y.ravel(), z.ravel()]), f, process=False)


@needs_oidn
def test_denoising_keeps_the_detail_of_deep_concavities():
    high, low, size = pitted(), flat_grid(2), 48
    kw = dict(size=size, samples=1, maps=["ao"], ray_distance=0.4, padding=0)
    ref = meshbake.bake(high, low, ao_rays=1024, denoise="off", **kw).maps["ao"]
    assert ref.min() < 0.2  # the pits do occlude
    interior = np.zeros((size, size), bool)
    interior[3:-3, 3:-3] = True
    ao = meshbake.bake(high, low, **kw).maps["ao"]  # the default rays, denoised
    err = np.abs(ao - ref)
    corr = laplacian_correlation(ao, ref, interior)
    # targets 0.008 / 0.03 against a 4096-ray reference (benchmarks/bench_denoise.py: 0.0077 / 0.026 at
    # 64^2); this 1024-ray reference carries ~0.0015 mean error of its own
    assert err.mean() <= 0.0095 and np.quantile(err, 0.99) <= 0.033 and corr >= 0.9, \
        (err.mean(), np.quantile(err, 0.99), corr)


SCAN_PIECE = Path(__file__).parent / "data" / "koala_piece.obj"
# mean, p99, Laplacian correlation at 96^2 against 512 rays: the default (160 rays) denoised 0.0031 / 0.021 /
# 0.83; each of these fails: the same rays undenoised 0.0034 / 0.021 / 0.79, the filter without keeping what
# stands out beyond the noise (denoise._keep_signal) 0.0035 / 0.028 / 0.75, 112 rays denoised 0.0034 / 0.024 /
# 0.74 (the default until 2026-12-18 06:00), a Gaussian blur (sigma 1) 0.0067 / 0.058 / 0.49
# (benchmarks/bench_denoise_scan.py has the 512^2 case)
MEAN, P99, CORR = 0.004, 0.027, 0.81


@needs_oidn
def test_denoised_ao_on_a_scanned_surface_keeps_its_detail():
    low, size = meshbake.load_mesh(SCAN_PIECE), 96
    kw = dict(size=size, samples=1, maps=["ao"], padding=0)
    ref = meshbake.bake(low, low, ao_rays=512, denoise="off", **kw).maps["ao"]
    interior, chart = chart_interiors(low, size)
    inside = chart >= 0
    assert ref[inside].min() < 0.5 and interior.sum() > 500  # it occludes itself; the figures have texels
    r = meshbake.bake(low, low, **kw)  # the default rays, denoised
    assert set(r.report["denoise"]) == {"ao"}
    mean, p99 = errors(r.maps["ao"], ref, inside)
    corr = laplacian_correlation(r.maps["ao"], ref, interior)
    assert mean <= MEAN and p99 <= P99 and corr >= CORR, (mean, p99, corr)


def test_without_the_extra_auto_is_a_silent_no_op(wall, no_oidn):
    assert not denoise.available()
    high, low = wall
    r = meshbake.bake(high, low, size=16, samples=1, maps=["ao", "thickness"], ray_distance=0.1, padding=0)
    assert r.report["denoise"] == {} and 0.99 * 16 * 16 * 128 <= r.report["map_rays"]["ao"] <= 16 * 16 * 128
    assert not any("denois" in w for w in r.report["warnings"])


def test_without_the_extra_on_is_a_one_line_error(wall, no_oidn, tmp_path):
    from helpers import assert_one_line_error, run_cli

    high, low = wall
    with pytest.raises(UsageError, match=r"meshbake\[denoise\]"):
        meshbake.bake(high, low, size=8, maps=["ao"], denoise="on")
    meshbake.bake(high, low, size=8, samples=1, maps=["normal"], ray_distance=0.1, denoise="on")  # no such map: fine
    high.export(tmp_path / "floor_high.ply")
    low.export(tmp_path / "floor_low.obj")
    proc = run_cli("bake", tmp_path / "floor_high.ply", tmp_path / "floor_low.obj", "-o", tmp_path / "out",
                   "--size", "8", "--maps", "ao", "--denoise", "on")
    assert_one_line_error(proc, 2, "meshbake[denoise]")
    assert not (tmp_path / "out").exists()


def test_denoise_off_and_bad_values(wall):
    high, low = wall
    with pytest.raises(UsageError, match="denoise"):
        meshbake.bake(high, low, size=8, maps=["ao"], denoise="maybe")
    r = meshbake.bake(high, low, size=16, samples=1, maps=["ao"], ray_distance=0.1, denoise="off", ao_rays=300)
    assert r.report["denoise"] == {}


@needs_oidn
def test_auto_denoises_only_below_256_rays(wall):
    high, low = wall
    kw = dict(size=16, samples=1, maps=["ao", "thickness"], ray_distance=0.1, padding=0)
    assert set(meshbake.bake(high, low, **kw).report["denoise"]) == {"ao", "thickness"}
    assert set(meshbake.bake(high, low, ao_rays=256, **kw).report["denoise"]) == {"thickness"}
