"""The maps that cast rays of their own (ao, bent_normal, thickness) against closed-form answers.

Ground truth, none of it from meshbake:
- AO on a floor beside a wall of finite height: 1 - Lambert's polygon form factor of the wall
  (the cosine-weighted fraction of the hemisphere the wall covers), exact.
- Bent normals on the same floor: the mean unoccluded direction by dense midpoint quadrature over
  the hemisphere, with the wall's visibility in closed form (ray-plane intersection).
- Thickness of a slab of thickness h measured up to D: E[min(h / cos theta, D)] under cosine
  weighting = 2h - h^2 / D.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from analytic import angle_deg, decode_rgb, flat_grid, quantise, texel_uv

import meshbake
from meshbake.baking.denoise import default_ao_rays
from meshbake.core.errors import UsageError
from meshbake.mesh.encode import vectors_to_rgb

WALL_H = 0.5
WALL = np.array([[0, -0.5, 0], [0, 1.5, 0], [0, 1.5, WALL_H], [0, -0.5, WALL_H]], float)  # the plane x = 0


def mesh(vertices, faces):
    return trimesh.Trimesh(np.asarray(vertices, float), np.asarray(faces), process=False)


@pytest.fixture(scope="module")
def floor_and_wall():
    """High: the unit floor (z = 0) and a wall standing on its edge x = 0; low: the floor, UV = (x, y)."""
    low = flat_grid(2)
    return trimesh.util.concatenate([mesh(low.vertices, low.faces), mesh(WALL, [[0, 1, 2], [0, 2, 3]])]), low


def form_factor(points, polygon):
    """Lambert: F = 1/(2 pi) sum_i angle(a_i, a_i+1) (unit(a_i x a_i+1) . n), n = +z, per point."""
    a = polygon[None] - points[:, None]
    a /= np.linalg.norm(a, axis=-1, keepdims=True)
    b = np.roll(a, -1, axis=1)
    c = np.cross(a, b)
    c /= np.linalg.norm(c, axis=-1, keepdims=True)
    angle = np.arccos(np.clip((a * b).sum(-1), -1.0, 1.0))
    return np.abs((angle * c[..., 2]).sum(axis=1)) / (2 * np.pi)


def texel_points(size):
    u, v = texel_uv(size, size)
    return np.column_stack([u.ravel(), v.ravel(), np.zeros(u.size)])


def bent_truth(points, n=160):
    """Cosine-weighted mean of the directions the wall leaves open, by an n x n midpoint rule."""
    x = (np.arange(n) + 0.5) / n
    X, Y = np.meshgrid(x, x)
    r, phi = np.sqrt(X.ravel()), 2 * np.pi * Y.ravel()  # Malley: uniform square -> cosine-weighted
    d = np.column_stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(1 - X.ravel())])
    out = np.empty_like(points)
    toward = d[:, 0] < 0
    for k, p in enumerate(points):
        t = -p[0] / d[toward, 0]  # where the ray meets the wall's plane
        y, z = p[1] + t * d[toward, 1], t * d[toward, 2]
        blocked = np.zeros(len(d), bool)
        blocked[toward] = (y >= WALL[0, 1]) & (y <= WALL[1, 1]) & (z <= WALL_H)
        out[k] = d[~blocked].sum(axis=0)
    return out / np.linalg.norm(out, axis=1, keepdims=True)


@pytest.mark.parametrize("samples", [1, 4, 9])
def test_ao_beside_a_wall_matches_lamberts_form_factor(floor_and_wall, samples):
    high, low = floor_and_wall
    size = 64
    r = meshbake.bake(high, low, size=size, samples=samples, maps=["ao"], ray_distance=0.1, padding=0)
    truth = 1.0 - form_factor(texel_points(size), WALL).reshape(size, size)
    err = np.abs(quantise(r.maps["ao"], 8) - truth)
    assert err.mean() <= 0.01 and np.quantile(err, 0.99) <= 0.03, (err.mean(), np.quantile(err, 0.99))
    assert truth.min() < 0.7  # the wall does occlude: the case is not trivially open
    full = size * size * default_ao_rays()  # spread over the samples, not multiplied
    assert 0.99 * full <= r.report["map_rays"]["ao"] <= full  # the wall is in sight of (nearly) every texel


def test_ao_of_an_open_floor_is_one_and_of_an_enclosed_floor_zero():
    low = flat_grid(2)
    r = meshbake.bake(mesh(low.vertices, low.faces), low, size=32, samples=4, maps=["ao", "bent_normal"],
                      ray_distance=0.1, padding=0, ao_rays=64)
    assert np.all(r.maps["ao"] == 1.0)
    bent = r.maps["bent_normal"].reshape(-1, 3)
    assert angle_deg(bent, np.array([0.0, 0.0, 1.0])).max() <= 1.0
    box = trimesh.creation.box(extents=(3, 3, 2), transform=trimesh.transformations.translation_matrix((0.5, 0.5, 0)))
    enclosed = trimesh.util.concatenate([mesh(low.vertices, low.faces), box])  # seen from inside: back faces
    r = meshbake.bake(enclosed, low, size=32, samples=1, maps=["ao"], ray_distance=0.1, padding=0, ao_rays=32)
    assert np.all(r.maps["ao"] == 0.0)


def test_adaptive_rays_stop_at_the_probe_where_nothing_is_in_sight_and_change_nothing_elsewhere(floor_and_wall,
                                                                                                 monkeypatch):
    from meshbake.maps import ao

    size, samples, rays = 32, 4, 80
    kw = dict(size=size, samples=samples, maps=["ao", "bent_normal"], ray_distance=0.1, padding=0, ao_rays=rays,
              denoise="off")
    low = flat_grid(2)
    r = meshbake.bake(mesh(low.vertices, low.faces), low, **kw)  # nothing to meet: every texel open
    per_sample = -(-rays // samples)
    probe = len(range(0, per_sample, ao.probe_step(per_sample, samples))) * samples
    assert r.report["map_rays"]["ao"] == size * size * probe == size * size * ao.PROBE_RAYS
    assert np.all(r.maps["ao"] == 1.0)
    assert angle_deg(r.maps["bent_normal"].reshape(-1, 3), np.array([0.0, 0.0, 1.0])).max() <= 0.01
    # Beside a wall every texel has the wall in sight: the two passes give the one-pass bake.
    high, low = floor_and_wall
    adaptive = meshbake.bake(high, low, **kw)
    monkeypatch.setattr(ao, "PROBE_FROM", 1 << 30)
    one_pass = meshbake.bake(high, low, **kw)
    assert one_pass.report["map_rays"]["ao"] == size * size * rays
    for name in ("ao", "bent_normal"):
        assert np.abs(adaptive.maps[name] - one_pass.maps[name]).max() <= 1e-6


def test_adaptive_rays_cast_the_rest_near_a_small_occluder(monkeypatch):
    """A thin post on an open floor: texels that see it (and their neighbours) get every ray, the far ones the
    probe only; against a 2048-ray bake the map is no worse than the one-pass bake."""
    from meshbake.maps import ao

    low = flat_grid(2)
    post = trimesh.creation.box(extents=(0.05, 0.05, 0.3), transform=trimesh.transformations.translation_matrix(
        (0.5, 0.5, 0.15)))
    high = trimesh.util.concatenate([mesh(low.vertices, low.faces), post])
    size = 32
    kw = dict(size=size, samples=1, maps=["ao"], ray_distance=0.01, padding=0, ao_rays=80, ao_distance=0.4,
              denoise="off")
    adaptive = meshbake.bake(high, low, **kw)
    monkeypatch.setattr(ao, "PROBE_FROM", 1 << 30)
    one_pass = meshbake.bake(high, low, **kw)
    assert size * size * 16 < adaptive.report["map_rays"]["ao"] < size * size * 80  # both kinds of texel
    assert one_pass.maps["ao"].min() < 0.9  # next to the post it is occluded
    reference = meshbake.bake(high, low, **{**kw, "ao_rays": 2048}).maps["ao"]
    err, err_one = np.abs(adaptive.maps["ao"] - reference), np.abs(one_pass.maps["ao"] - reference)
    assert err.mean() <= 1.1 * err_one.mean() and err.max() <= err_one.max() + 1 / 255


def test_ao_distance_limits_the_occluders():
    low = flat_grid(2)
    lid = mesh(low.vertices + [0, 0, 0.5], low.faces[:, ::-1])  # a ceiling 0.5 above the floor
    high = trimesh.util.concatenate([mesh(low.vertices, low.faces), lid])
    near = meshbake.bake(high, low, size=16, samples=1, maps=["ao"], ray_distance=0.1, padding=0, ao_distance=0.25)
    far = meshbake.bake(high, low, size=16, samples=1, maps=["ao"], ray_distance=0.1, padding=0, ao_rays=256)
    assert np.all(near.maps["ao"] == 1.0)  # the ceiling is further than 0.25 along every ray
    truth = 1.0 - form_factor(texel_points(16), low.vertices[[0, 1, 3, 2]] + [0, 0, 0.5]).reshape(16, 16)
    assert np.abs(far.maps["ao"] - truth).mean() <= 0.01  # unlimited: the whole ceiling occludes


def test_bent_normals_beside_a_wall_match_quadrature(floor_and_wall):
    high, low = floor_and_wall
    size = 32
    r = meshbake.bake(high, low, size=size, samples=1, maps=["bent_normal", "ao"], ray_distance=0.1, padding=0)
    # The floor's tangent frame is (x, y, z), so tangent space is world space here; decode the 8-bit PNG value.
    got = decode_rgb(quantise(vectors_to_rgb(r.maps["bent_normal"]), 8)).reshape(-1, 3)
    err = angle_deg(got, bent_truth(texel_points(size)))
    assert err.mean() <= 1.5 and np.quantile(err, 0.99) <= 3.0, (err.mean(), np.quantile(err, 0.99))
    full = size * size * default_ao_rays()
    assert set(r.report["map_rays"]) == {"ao"} and 0.99 * full <= r.report["map_rays"]["ao"] <= full  # one set


def test_ray_maps_do_not_depend_on_threads(floor_and_wall):
    high, low = floor_and_wall
    kw = dict(size=32, samples=4, maps=["ao", "thickness"], ray_distance=0.1, padding=0, ao_rays=16,
              thickness_rays=8)
    one, two = (meshbake.bake(high, low, threads=t, **kw) for t in (1, 2))
    for name in one.maps:
        np.testing.assert_array_equal(one.maps[name], two.maps[name])


def test_thickness_of_a_slab_matches_the_closed_form():
    h, reach = 0.05, 0.2
    slab = trimesh.creation.box(extents=(5, 5, h), transform=trimesh.transformations.translation_matrix(
        (0.5, 0.5, h / 2)))
    low = flat_grid(2)
    low.vertices[:, 2] = h
    r = meshbake.bake(slab, low, size=16, samples=1, maps=["thickness"], ray_distance=0.01, padding=0,
                      thickness_distance=reach)
    expected = 2 * h - h * h / reach
    np.testing.assert_allclose(r.maps["thickness"], expected, rtol=0.05)


def test_thickness_grows_with_a_wedge():
    # z from 0 up to 0.05 + 0.1 x over x, y in [-1, 2]; the low is its top over the unit square.
    box = trimesh.creation.box(extents=(3, 3, 1), transform=trimesh.transformations.translation_matrix(
        (0.5, 0.5, 0.5)))
    v = box.vertices.copy()
    top = v[:, 2] > 0.5
    v[top, 2] = 0.05 + 0.1 * (v[top, 0] + 1)
    wedge = mesh(v, box.faces)
    low = flat_grid(9)
    low.vertices[:, 2] = 0.05 + 0.1 * (low.vertices[:, 0] + 1)
    r = meshbake.bake(wedge, low, size=32, samples=1, maps=["thickness"], ray_distance=0.01, padding=0,
                      thickness_rays=64)
    columns = r.maps["thickness"].mean(axis=0)  # u runs along x
    assert np.all(np.diff(columns) > 0)
    assert r.report["maps"]["thickness"]["min"] < r.report["maps"]["thickness"]["max"]


def test_ray_maps_are_written_with_their_ranges(floor_and_wall, tmp_path):
    from meshbake.io.gltf import read_glb
    from meshbake.io.png_read import read_png

    high, low = floor_and_wall
    r = meshbake.bake(high, low, size=32, samples=1, maps=["normal", "ao", "bent_normal", "thickness"],
                      ray_distance=0.1, padding=2, ao_rays=16, thickness_rays=8, bit_depth=16)
    files = r.save(tmp_path, "floor")
    assert {p.name for p in files.values()} >= {"floor_ao.png", "floor_bent_normal.png", "floor_thickness.png"}
    report = json.loads((tmp_path / "floor_report.json").read_text())
    thick, info = read_png(tmp_path / "floor_thickness.png")
    lo, hi = report["maps"]["thickness"]["min"], report["maps"]["thickness"]["max"]
    assert info["text"]["meshbake:thickness_min"] == repr(lo) and info["text"]["meshbake:thickness_max"] == repr(hi)
    assert info["bit_depth"] == 16 and np.all(thick == 0)
    # Below the floor there is nothing: every ray escapes and counts the high's bounding-box diagonal.
    assert lo == hi == pytest.approx(np.linalg.norm(high.extents), rel=1e-6)
    ao, info = read_png(tmp_path / "floor_ao.png")
    assert info["bit_depth"] == 16 and ao.ndim == 2
    np.testing.assert_allclose(ao, r.maps["ao"], atol=1 / 65535)
    glb = read_glb(tmp_path / "floor.glb")
    assert glb["occlusion_texture_png"] == (tmp_path / "floor_ao.png").read_bytes()
    assert glb["normal_texture_png"] == (tmp_path / "floor_normal.png").read_bytes()


def test_glb_with_occlusion_passes_the_khronos_validator(floor_and_wall, tmp_path):
    try:
        from tests.gltf_validator import ValidatorUnavailable, format_messages, validate
    except ImportError:
        from gltf_validator import ValidatorUnavailable, format_messages, validate
    high, low = floor_and_wall
    r = meshbake.bake(high, low, size=16, samples=1, maps=["normal", "ao"], ray_distance=0.1, ao_rays=8)
    path = r.save(tmp_path, "floor")["glb"]
    try:
        issues = validate(path)
    except ValidatorUnavailable as e:
        pytest.skip(str(e))
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, format_messages(issues)


@pytest.mark.parametrize("option, value", [("ao_rays", 0), ("ao_rays", 4097), ("thickness_rays", 0),
                                           ("ao_rays", 2.5), ("ao_distance", 0.0), ("ao_distance", float("nan")),
                                           ("thickness_distance", float("inf")), ("thickness_distance", -1.0)])
def test_bad_ray_options_are_usage_errors(floor_and_wall, option, value):
    high, low = floor_and_wall
    with pytest.raises(UsageError, match=option.replace("_", "-")):
        meshbake.bake(high, low, size=8, maps=["ao", "thickness"], **{option: value})


def test_an_ao_option_without_its_map_warns(floor_and_wall):
    high, low = floor_and_wall
    r = meshbake.bake(high, low, size=8, samples=1, maps=["normal"], ray_distance=0.1, ao_rays=64)
    assert any("--ao-rays" in w and "ao" in w for w in r.report["warnings"])
    assert "ao_rays" not in r.report["settings"]


@pytest.fixture(scope="module")
def wall_files(floor_and_wall, tmp_path_factory):
    high, low = floor_and_wall
    d = tmp_path_factory.mktemp("wall")
    high.export(d / "floor_high.ply")
    low.export(d / "floor_low.obj")
    return d / "floor_high.ply", d / "floor_low.obj"


@pytest.mark.parametrize("flags, needle", [(["--ao-rays", "0"], "ao-rays must be between 1 and 4096"),
                                           (["--thickness-rays", "5000"], "thickness-rays must be between 1 and 4096"),
                                           (["--ao-distance", "nan"], "ao-distance must be a finite number"),
                                           (["--thickness-distance", "-2"], "thickness-distance must be greater than 0")])
def test_cli_bad_ray_options_exit_2_and_write_nothing(wall_files, tmp_path, flags, needle):
    from helpers import assert_one_line_error, run_cli

    proc = run_cli("bake", *wall_files, "-o", tmp_path / "out", "--size", "8", "--maps", "ao,thickness", *flags)
    assert_one_line_error(proc, 2, needle)
    assert not (tmp_path / "out").exists()


def test_cli_bakes_ray_maps_and_warns_about_unused_options(wall_files, tmp_path):
    from helpers import run_cli

    proc = run_cli("bake", *wall_files, "-o", tmp_path, "--size", "16", "--samples", "1", "--maps",
                   "normal,ao,bent-normal,thickness", "--ao-rays", "8", "--thickness-rays", "4",
                   "--ray-distance", "0.1")
    assert proc.returncode == 0, proc.stderr
    assert {"floor_ao.png", "floor_bent_normal.png", "floor_thickness.png"} <= {p.name for p in tmp_path.iterdir()}
    settings = json.loads((tmp_path / "floor_report.json").read_text())["settings"]
    assert (settings["ao_rays"], settings["thickness_rays"]) == (8, 4)
    proc = run_cli("bake", *wall_files, "-o", tmp_path / "n", "--size", "8", "--maps", "normal",
                   "--thickness-distance", "1", "--ray-distance", "0.1")
    assert proc.returncode == 0, proc.stderr
    assert "warning: --thickness-distance has no effect without --maps thickness" in proc.stderr


def test_batch_settings_take_the_ray_maps_and_their_options(tmp_path):
    from meshbake.batch.config import Config

    (tmp_path / "meshbake.toml").write_text('maps = ["ao", "bent-normal"]\nao-rays = 32\nao_distance = 2\n')
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "meshbake.toml").write_text("thickness_rays = 16\n")
    settings, _ = Config(tmp_path).settings_for("sub")
    assert settings["maps"] == ["ao", "bent_normal"]
    assert (settings["ao_rays"], settings["ao_distance"]) == (32, 2.0)
    assert "thickness_rays" not in settings  # not a map of this bake: left out of its settings (and key)
    for text, needle in (("ao_rays = 0\n", "ao-rays must be between 1 and 4096"), ("ao_rays = 1.5\n", "an integer"),
                         ("thickness_distance = -1\n", "must be greater than 0")):
        (tmp_path / "sub" / "meshbake.toml").write_text(text)
        with pytest.raises(UsageError, match=needle):
            Config(tmp_path).settings_for("sub")


def test_a_new_map_is_one_spec_in_the_registry(floor_and_wall, tmp_path, monkeypatch):
    """The pipeline, finish, files and report loop over the registry: a map of hit positions needs nothing else."""
    from meshbake.maps import MAPS
    from meshbake.maps.spec import MapSpec, range_report

    spec = MapSpec(name="hit_position", help="hit points", suffix="_hit_position.png", channels=3, combine="mean",
                   background=0.0, sample=lambda s: s.position, image=lambda r, m, c: (np.clip(m, 0, 1), 16, None),
                   needs=frozenset({"position"}), report=lambda m, valid: range_report(m[..., 0], valid))
    monkeypatch.setitem(MAPS, "hit_position", spec)
    high, low = floor_and_wall
    r = meshbake.bake(high, low, size=16, samples=4, maps=["hit-position"], ray_distance=0.1, padding=0)
    u, v = texel_uv(16, 16)
    np.testing.assert_allclose(r.maps["hit_position"], np.stack([u, v, np.zeros_like(u)], -1), atol=1e-6)
    assert r.report["maps"]["hit_position"]["max"] == pytest.approx(u.max())
    files = r.save(tmp_path, "floor")
    assert files["hit_position"].name == "floor_hit_position.png"


def test_bent_normals_of_an_open_surface_are_its_normal_map(tmp_path):
    """Nothing occludes a convex high: the bent normal map is the normal map, in the same frame and convention."""
    from analytic import smooth_sphere

    from meshbake.io.png_read import read_png

    ico = trimesh.creation.icosphere(subdivisions=2)
    low = trimesh.Trimesh(ico.vertices * 0.99, ico.faces, process=False)
    r = meshbake.bake(smooth_sphere(5), low, size=64, samples=4, maps=["normal", "bent_normal", "ao"],
                      ao_rays=32, normal_convention="directx")  # auto: bent normals are not denoised
    assert np.all(r.maps["ao"][r.valid] == 1.0)
    err = angle_deg(r.maps["bent_normal"][r.valid], r.maps["normal"][r.valid])
    assert err.max() <= 0.1
    files = r.save(tmp_path, "ball")
    bent, normal = read_png(files["bent_normal"])[0], read_png(files["normal"])[0]
    assert np.abs(bent - normal).max() <= 1.5 / 255  # directx green in both: a shader decodes both alike
