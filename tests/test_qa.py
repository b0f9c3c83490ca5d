"""The bake QA sheet finds planted faults: a ray distance too short, the green channel flipped, a chart
scaled to a quarter. Ground truth comes from the analytic surfaces and UV layouts built here, not from
the QA code; bakes are 64-128 texels, renders 128 x 128 per view."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from analytic import bumpy_sphere, flat_grid, heightfield_mesh, texel_uv

import meshbake
from meshbake.core.errors import MeshbakeError

SIZE = 96


def dome_height(x, y, top=0.2):
    return top * np.exp(-((x - 0.5) ** 2 + (y - 0.5) ** 2) / 0.02)


def dome(x, y):
    """h, h_x, h_y of a 0.2-tall dome in the middle of the unit square."""
    h = dome_height(x, y)
    return h, -h * (x - 0.5) / 0.01, -h * (y - 0.5) / 0.01


def test_short_ray_distance_near_limit_hits_sit_where_the_high_is_far():
    high = heightfield_mesh(128, field=dome)
    d = 0.05
    short = meshbake.bake(high, flat_grid(2), size=SIZE, samples=1, maps=("normal",), ray_distance=d, qa_figures=True)
    right = meshbake.bake(high, flat_grid(2), size=SIZE, samples=1, maps=("normal",), qa_figures=True)
    qa_short, qa_right = short.report["qa"], right.report["qa"]
    print(f"near-limit hits: ray distance {d}: {qa_short['near_limit_pct']:.2f}%, "
          f"auto ({right.report['ray_distance']:.3f}): {qa_right['near_limit_pct']:.2f}%")
    assert qa_short["near_limit_pct"] > 1.0 and qa_right["near_limit_pct"] < 1.0
    u, v = texel_uv(SIZE, SIZE)
    z = dome_height(u, v)
    flagged = short.qa["images"]["near_limit"] > 0.5
    far = z > d  # the high lies beyond the ray's reach here (the truth, from the field)
    assert flagged[far].mean() > 0.95  # every far texel is flagged ...
    assert (z[flagged] > 0.75 * d).mean() > 0.95  # ... and the flags sit where the high is far (within 10%)


def box_with_charts(shrink_face=None):
    """A unit cube, 24 corners, one UV chart per side in a 3 x 2 grid; side ``shrink_face`` at a quarter."""
    box = trimesh.creation.box()
    V = np.asarray(box.vertices)[box.faces].reshape(-1, 3)
    F = np.arange(len(V)).reshape(-1, 3)
    fn = np.repeat(np.asarray(box.face_normals), 3, axis=0)
    axis = np.abs(fn).argmax(axis=1)
    side = axis * 2 + (fn[np.arange(len(fn)), axis] > 0)
    uv = np.zeros((len(V), 2))
    for s in range(6):
        on = side == s
        a, b = [k for k in range(3) if k != s // 2]
        local = V[on][:, [a, b]] + 0.5  # [0, 1]^2
        scale = 0.25 if s == shrink_face else 1.0
        local = 0.5 + (local - 0.5) * 0.9 * scale
        uv[on] = (local + [s % 3, s // 3]) / [3.0, 2.0]
    mesh = trimesh.Trimesh(V, F, process=False, visual=trimesh.visual.TextureVisuals(uv=uv))
    return mesh, side[::3]


def test_a_chart_scaled_to_a_quarter_is_flagged_by_its_density():
    low, side = box_with_charts(shrink_face=4)
    high = trimesh.creation.box(extents=(1.02, 1.02, 1.02))
    r = meshbake.bake(high, low, size=SIZE, samples=1, maps=("normal",), unwrap="never", qa_figures=True)
    qa = r.report["qa"]
    print(f"density p5 {qa['density_p5']}, p95 {qa['density_p95']}")
    assert qa["density_p5"] < 0.5 and 0.9 < qa["density_p95"] < 1.3
    density = r.qa["images"]["density"]
    u, v = texel_uv(SIZE, SIZE)
    cell = np.floor(u * 3).astype(int) + 3 * np.floor(v * 2).astype(int)  # the grid cell of each texel
    flagged = density < 0.5
    assert flagged.any() and np.all(cell[flagged] == 4)  # only the shrunk chart's texels
    assert np.all(flagged[(cell == 4) & np.isfinite(density)])
    same = meshbake.bake(high, box_with_charts()[0], size=SIZE, samples=1, maps=("normal",), unwrap="never", qa_figures=True)
    assert same.report["qa"]["density_p5"] > 0.9  # no chart scaled: nothing flagged


def gl_available():
    from meshbake.preview.renderer import get_context

    try:
        get_context()
    except MeshbakeError as exc:
        return str(exc)
    return None


def test_flipped_green_doubles_the_rendered_error(tmp_path):
    why = gl_available()
    if why is not None:
        pytest.skip(why)
    from meshbake.preview.qa import rendered_error

    high = bumpy_sphere(amp=0.06)
    ico = trimesh.creation.icosphere(subdivisions=2)
    low = trimesh.Trimesh(ico.vertices, ico.faces, process=False)
    r = meshbake.bake(high, low, size=128, samples=1, maps=("normal",), qa=True)
    right = r.report["qa"]["rendered_error"]
    assert set(right) == {"+x", "-x", "+y", "-y", "+z", "-z"}
    flipped = r.maps["normal"] * [1.0, -1.0, 1.0]
    wrong = rendered_error(high, r.low, r.tangents, flipped, 128)
    ratios = {v: wrong[v]["p99"] / right[v]["p99"] for v in right}
    print("rendered error p99, right -> green flipped:",
          ", ".join(f"{v} {right[v]['p99']:.1f} -> {wrong[v]['p99']:.1f}" for v in right))
    total = sum(wrong[v]["p99"] for v in right) / sum(right[v]["p99"] for v in right)
    assert total >= 2.0 and min(ratios.values()) > 1.5  # doubled over the 6 views, up in every one
    files = r.save(tmp_path, "sph")
    assert files["qa"].name == "sph_qa.png"
    from PIL import Image

    page = np.asarray(Image.open(files["qa"]))
    assert page.ndim == 3 and page.shape[1] >= 1024
    report = json.loads(files["report"].read_text())
    assert report["qa"]["sheet"] == "sph_qa.png" and report["qa"]["rendered_error"]["+z"]["p99"] > 0


def test_without_opengl_the_sheet_has_a_note_and_the_bake_goes_on(tmp_path, monkeypatch):
    from meshbake.preview import qa as preview_qa

    def broken(*args):
        raise MeshbakeError("OpenGL is not available (test)")

    monkeypatch.setattr(preview_qa, "rendered_error", broken)
    r = meshbake.bake(heightfield_mesh(32), flat_grid(2), size=32, samples=1, maps=("normal",), qa=True)
    assert r.report["qa"]["rendered_error"] == {"skipped": "OpenGL is not available (test)"}
    files = r.save(tmp_path, "plate")
    assert files["qa"].exists() and not list(tmp_path.glob("*.part*"))


def test_qa_figures_always_there_sheet_only_when_asked(tmp_path):
    plain = meshbake.bake(heightfield_mesh(32), flat_grid(2), size=32, samples=1, maps=("normal",))
    assert "qa" not in plain.report  # a plain bake pays nothing for the QA
    r = meshbake.bake(heightfield_mesh(32), flat_grid(2), size=32, samples=1, maps=("normal",), qa_figures=True)
    qa = r.report["qa"]
    assert qa["misses_pct"] == 0.0 and qa["skew_p99_deg"] < 1e-3  # flat low: rays along the face normal
    assert abs(qa["density_p5"] - 1.0) < 1e-6 and "rendered_error" not in qa
    files = r.save(tmp_path, "plate")
    assert "qa" not in files and not (tmp_path / "plate_qa.png").exists()
