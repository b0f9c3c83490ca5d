"""HTML reports (meshbake.report): the files, their data, and the page in a real browser.

Ground truth: an analytic bumpy sphere baked by meshbake from files on disk; the browser's image of the
high (rendered by three.js from the high's own geometry) is the reference the normal-mapped low is held
to, as in test_preview. The browser is headless Chromium with SwiftShader WebGL and no network
(every host resolves to nothing, a dead proxy): skipped only where no chromium is installed.
"""

from __future__ import annotations

import base64
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import trimesh
from helpers import assert_one_line_error, chromium, needs_chromium, run_cli, shot

import meshbake
from meshbake.core.errors import InputError
from meshbake.report import page as P

BACKGROUND = (0x2b, 0x2f, 0x36)  # the viewer's clear colour (report.js)


def bumpy_sphere(subdivisions=4, amp=0.06):
    s = trimesh.creation.icosphere(subdivisions=subdivisions)
    d = np.asarray(s.vertices)
    d = d / np.linalg.norm(d, axis=1)[:, None]
    r = 1 + amp * np.sin(5 * d[:, 0]) * np.sin(5 * d[:, 1] + 1) * np.sin(5 * d[:, 2] + 2)
    return trimesh.Trimesh(d * r[:, None], s.faces, process=False)


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    d = tmp_path_factory.mktemp("report")
    bumpy_sphere().export(d / "sph_high.ply")
    ico = trimesh.creation.icosphere(subdivisions=2)
    trimesh.Trimesh(ico.vertices, ico.faces, process=False).export(d / "sph_low.obj")
    out = d / "out"
    result = meshbake.bake(str(d / "sph_high.ply"), str(d / "sph_low.obj"), size=128, samples=1,
                           maps="normal,height,misses")
    result.save(out, "sph")
    index = meshbake.report(out)
    return d, out, index


def data_of(path: Path, name: str):
    text = path.read_text()
    prefix = f"window.{name} = "
    assert text.startswith(prefix) and text.rstrip().endswith(";")
    return json.loads(text[len(prefix):].rstrip()[:-1])


def test_page_files_and_data(baked):
    d, out, index = baked
    assert index == out / "index.html"
    html = index.read_text()
    scripts = re.findall(r'<script src="([^"]+)"', html)
    assert scripts == ["report_files/three.min.js", "report_files/GLTFLoader.js", "report_files/OrbitControls.js",
                       "report_files/report.js", "sph_report_data.js"]
    assert 'type="module"' not in html and "fetch(" not in (out / "report_files/report.js").read_text()
    for s in scripts:
        assert (out / s).is_file()
    data = data_of(out / "sph_report_data.js", "MESHBAKE_PAGE")
    maps = {m["name"]: m for m in data["maps"]}
    assert set(maps) == {"normal", "height", "misses"}
    assert maps["normal"]["bits"] == 8 and maps["normal"]["channels"] == 3 and maps["normal"]["size"] == [128, 128]
    assert maps["height"]["bits"] == 16 and maps["misses"]["bits"] == 8
    lo, hi = maps["height"]["physical"]["height"]  # the PNG's own text chunks, in object units
    assert -0.12 < lo < 0 < hi < 0.12  # the bumps are +-0.06 about a sphere the low sits inside
    assert 0 <= maps["normal"]["range"][2][0] and maps["normal"]["range"][2][1] == 1.0  # blue up to 1
    assert data["report"]["rays"] > 0 and data["glb"] == "sph.glb"
    assert data["high_files"] == [str(d / "sph_high.ply")]
    assert data["high_note"] == "high: 5,120 faces"
    glb_js = (out / "sph_report_glb.js").read_text()
    assets = json.loads(glb_js.split("] = ", 1)[1].rstrip().rstrip(";"))
    assert base64.b64decode(assets["low"]) == (out / "sph.glb").read_bytes()
    assert base64.b64decode(assets["high"])[:4] == b"glTF"
    assert set(assets["maps"]) == {"normal", "height", "misses"}
    assert all(v.startswith("data:image/png;base64,") for v in assets["maps"].values())


def test_nothing_from_the_network(baked):
    _, out, _ = baked
    for f in out.rglob("*"):
        if not f.is_file() or f.suffix not in (".html", ".js", ".css"):
            continue
        if f.parent.name == P.FILES_DIR and f.name in P.VENDOR:  # three.js as shipped: URLs only in comments
            assert f.read_bytes() == (Path(P.__file__).parent / "vendor" / f.name).read_bytes()
            continue
        assert not re.search(r"https?://", f.read_text()), f
    licence = (out / P.FILES_DIR / "LICENSE").read_text()
    assert "MIT License" in licence and "three.js authors" in licence


def test_high_decimated_for_the_page(baked, tmp_path):
    d, out, _ = baked
    glb, note = P._high_glb([d / "sph_high.ply"], 1000)
    assert note == "high: decimated for the page to 1,000 faces (limit 1,000) from 5,120" or "to 1,0" in note
    import io

    mesh = trimesh.load(io.BytesIO(base64.b64decode(glb)), file_type="glb", force="mesh")
    assert len(mesh.faces) <= 1000


def test_no_bakes_one_line(tmp_path):
    (tmp_path / "empty").mkdir()
    assert_one_line_error(run_cli("report", tmp_path / "empty"), 1, "no bakes here")
    assert_one_line_error(run_cli("report", tmp_path / "missing"), 1, "not a folder")
    with pytest.raises(InputError):
        meshbake.report(tmp_path / "empty")


def test_cli_report_and_bake_flag(baked, tmp_path):
    d, _, _ = baked
    out = tmp_path / "o"
    proc = run_cli("bake", d / "sph_high.ply", d / "sph_low.obj", "-o", out, "--size", "32", "--samples", "1",
                   "--maps", "normal", "--report", "html")
    assert proc.returncode == 0, proc.stderr
    assert (out / "index.html").is_file() and f"report: {out / 'index.html'}" in proc.stderr
    assert run_cli("report", out, "-q").returncode == 0


def _batch(tmp_path, baked):
    """A hand-built batch report: one real bake (b/good), a failure, a QA-flagged asset without files."""
    d, _, _ = baked
    out = tmp_path / "batch"
    shutil.copytree(baked[1], out / "b", ignore=shutil.ignore_patterns("index*", "report_files", "*_report_*"))
    good = {"id": "b/sph", "folder": "b", "name": "sph", "status": "baked", "reason": "new", "high": "sph_high.ply",
            "outputs": ["b/sph_report.json", "b/sph.glb"], "wall_s": 1.5, "hit_fraction": 1.0, "warnings": [],
            "qa": {"misses_pct": 0.0, "near_limit_pct": 0.0, "density_p5": 0.9, "density_p95": 1.1}}
    bad = {"id": "a/broken", "status": "failed", "reason": "no ray hit the high mesh", "outputs": [], "warnings": []}
    flagged = {"id": "c/flag", "status": "baked", "reason": "new", "outputs": [], "wall_s": 0.5, "hit_fraction": 0.9,
               "warnings": ["low UV coverage"], "qa": {"misses_pct": 2.5, "near_limit_pct": 9.0}}
    rep = {"meshbake": "x", "assets_root": str(d), "out": str(out), "executor": "local", "workers": 1,
           "timings_s": {"total": 2.0}, "warnings": [],
           "counts": {"total": 3, "baked": 2, "failed": 1, "skipped": 0, "unpaired": 0},
           "assets": [bad, good, flagged]}
    (out / "batch_report.json").write_text(json.dumps(rep))
    return out


def test_batch_page_data(baked, tmp_path):
    out = _batch(tmp_path, baked)
    index = meshbake.report(out)
    html = index.read_text()
    assert "three.min.js" not in html  # the table loads no three.js and no GLB
    data = data_of(out / "index_data.js", "MESHBAKE_BATCH")
    rows = {r["id"]: r for r in data["assets"]}
    assert rows["b/sph"]["page"] == "b/sph_report.html" and (out / "b/sph_report.html").is_file()
    assert rows["b/sph"]["thumb"] == "b/sph_report_thumb.png" and (out / rows["b/sph"]["thumb"]).is_file()
    assert rows["c/flag"]["flags"] == ["misses 2.50%", "near-limit hits 9.0%"] and rows["b/sph"]["flags"] == []
    assert "page" not in rows["a/broken"] and data["flagged"] == 1
    assert '"../index.html"' in (out / "b/sph_report.html").read_text()


# --- in a real browser ----------------------------------------------------------------------------------

def psnr(a, b, mask):
    d = (a.astype(np.float64) - b.astype(np.float64))[mask]
    return 10 * np.log10(255.0 ** 2 / np.mean(d ** 2))


@needs_chromium
def test_browser_viewer_shows_the_asset_and_the_normal_map_helps(baked, tmp_path):
    _, out, index = baked
    url = index.as_uri() + "#viewer&mode=side&eye=1.2,0.9,2.6&light=-0.4,0.6,0.7"
    # One Chromium launch: the two views in 512x256 frames, one above the other.
    frames = "".join(f'<iframe src="{url}&maps={m}" width="512" height="256" style="display:block;border:0">'
                     "</iframe>" for m in ("normal", "none"))
    both = tmp_path / "both.html"
    both.write_text(f'<!doctype html><body style="margin:0;background:#000">{frames}</body>')
    views = shot(tmp_path, both.as_uri(), size=(512, 512))
    mapped, plain = views[:256], views[256:]
    low_m, high = mapped[:, :256], mapped[:, 256:]
    low_p, high_p = plain[:, :256], plain[:, 256:]
    assert np.array_equal(high, high_p)  # the same high, camera and light in both
    cover = [np.abs(im.astype(int) - BACKGROUND).sum(-1) > 12 for im in (low_m, high, low_p)]
    for c in cover:  # not blank, framed: a disc filling a good part of the view
        assert 0.15 < c.mean() < 0.75 and not c[0].any() and not c[-1].any()
    iou = (cover[0] & cover[1]).sum() / (cover[0] | cover[1]).sum()
    assert iou > 0.9  # the low's silhouette is the high's
    from scipy.ndimage import binary_erosion

    both = binary_erosion(cover[0] & cover[1] & cover[2], iterations=3)  # inside: not the faceted outline
    p_map, p_plain = psnr(low_m, high, both), psnr(low_p, high, both)
    print(f"browser: normal-mapped low {p_map:.2f} dB, low without its map {p_plain:.2f} dB, silhouette IoU {iou:.3f}")
    assert p_map > 30.0 and p_map > p_plain + 4.0  # measured 37.5 dB against 29.4 dB


@needs_chromium
def test_browser_full_page_no_errors_and_batch_order(baked, tmp_path):
    _, out, index = baked
    proc, errors = chromium(index.as_uri(), "--dump-dom", until='data-viewer="rendered"')
    assert not errors and 'data-viewer="rendered"' in proc.stdout, proc.stderr[-2000:]
    assert "JSERROR" not in proc.stdout and 'data-map="height"' in proc.stdout
    batch = _batch(tmp_path, baked)
    meshbake.report(batch)
    proc, errors = chromium((batch / "index.html").as_uri(), "--dump-dom", until='data-table="rendered"')
    assert not errors and 'data-table="rendered"' in proc.stdout, proc.stderr[-2000:]
    order = re.findall(r'<tr data-id="([^"]+)"', proc.stdout)
    assert order == ["a/broken", "c/flag", "b/sph"]  # failed, then flagged, then the rest
    assert '<a href="b/sph_report.html">' in proc.stdout
