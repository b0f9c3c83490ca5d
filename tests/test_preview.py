"""The GL preview, headless (EGL, Mesa's llvmpipe): renders checked against independent references.

References are never made by the technique under test: the high-poly (or the real
heightfield) rendered with plain ``phong`` is the ground truth for the normal-mapped,
parallax-mapped or displaced low. Maps are baked with ``meshbake.bake`` and read back
from the files it saves, as a user would. Renders are 256x256 or smaller.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import trimesh
from analytic import bumps, bumpy_sphere, flat_grid, heightfield_mesh, texel_uv
from helpers import assert_one_line_error, run_cli, run_cli_process

import meshbake
from meshbake.core.errors import InputError, MeshbakeError, UsageError
from meshbake.preview import MODES, render
from meshbake.preview import renderer as R
from meshbake.preview.camera import default_camera
from meshbake.preview.scene import WELSH_SCALE, prepare

SIZE = (256, 256)


def psnr(a, b, mask):
    d = (a.astype(np.float64) - b.astype(np.float64))[mask]
    return 10 * np.log10(255.0 ** 2 / np.mean(d ** 2))


def rmse(a, b, mask):
    return float(np.sqrt(np.mean((a.astype(np.float64) - b.astype(np.float64))[mask] ** 2)))


def with_uv(mesh):
    """The heightfield with UV = (x, y), so a checker lands where it does on the flat plate."""
    mesh.visual = trimesh.visual.TextureVisuals(uv=np.asarray(mesh.vertices)[:, :2].copy())
    return mesh


@pytest.fixture(scope="module")
def sphere(tmp_path_factory):
    """A bumpy sphere (20k faces) baked onto an icosphere(2) that meshbake unwraps."""
    d = tmp_path_factory.mktemp("sphere")
    high = bumpy_sphere()
    ico = trimesh.creation.icosphere(subdivisions=2)
    low = trimesh.Trimesh(ico.vertices, ico.faces, process=False)
    files = meshbake.bake(high, low, size=256, samples=4, maps=("normal", "height")).save(d, "sph")
    return high, files


@pytest.fixture(scope="module")
def plate(tmp_path_factory):
    """The analytic heightfield baked onto the flat unit square (2 triangles)."""
    d = tmp_path_factory.mktemp("plate")
    high = with_uv(heightfield_mesh(256))
    files = meshbake.bake(high, flat_grid(2), size=256, samples=4, maps=("normal", "height")).save(d, "plate")
    return high, files


def plate_render(files, mode, **kw):
    return render(files["glb"], mode=mode, normal_map=files["normal"], height_map=files["height"], **kw)


# --- determinism, coverage, orientation -----------------------------------------------------------

@pytest.mark.parametrize("mode", MODES)
def test_deterministic_and_not_blank(plate, mode):
    _, files = plate
    kw = dict(albedo="checker", eye=(0.9, -0.5, 1.1), target=(0.5, 0.5, 0), up=(0, 0, 1), light=(0.3, -0.4, 0.9),
              size=(192, 128) if mode == "compare" else (128, 128))
    a = plate_render(files, mode, **kw)
    b = plate_render(files, mode, **kw)
    assert a.dtype == np.uint8 and a.shape == (kw["size"][1], kw["size"][0], 3)
    assert np.array_equal(a, b)
    assert a.std() > 20 and len(np.unique(a.reshape(-1, 3), axis=0)) >= 3


def test_png_orientation_and_handedness():
    """Top of the image = +Y = v = 1; +X to the right (right-handed, looking down -Z)."""
    albedo = np.zeros((64, 64, 3))
    albedo[:32, :, 0] = 1.0  # top half (v > 0.5) red
    albedo[:, 32:, 2] = 1.0  # right half (u > 0.5) blue
    img = render(flat_grid(2), mode="phong", albedo=albedo, eye=(0.5, 0.5, 1.2), target=(0.5, 0.5, 0),
                 light=(0, 0, 1), size=(64, 64))
    tl, tr, bl, br = img[8, 8], img[8, 56], img[56, 8], img[56, 56]
    assert tl[0] > 150 and tl[2] < 50 and tr[0] > 150 and tr[2] > 150
    assert bl[0] < 50 and bl[2] < 50 and br[0] < 50 and br[2] > 150


def test_default_camera_frames_and_up():
    cam = default_camera((0, 0, 0), 1.0)
    assert np.allclose(cam.up, (0, 1, 0)) and np.linalg.norm(cam.eye) > 2.5
    down = default_camera((0, 0, 0), 1.0, eye=(0.1, 5, 0))  # within 10 degrees of +Y: up becomes +Z
    assert np.allclose(down.up, (0, 0, 1))
    _, cov = render(bumpy_sphere(3), mode="phong", size=(96, 96), with_coverage=True)
    assert 0.3 < cov.mean() < 0.8 and not cov[0].any() and not cov[-1].any()  # framed, with a margin
    with pytest.raises(UsageError, match="parallel"):
        default_camera((0, 0, 0), 1.0, eye=(0, 0, 5), up=(0, 0, 1))


# --- the techniques against references ------------------------------------------------------------

def test_normal_map_low_looks_like_high(sphere):
    high, files = sphere
    kw = dict(eye=(1.2, 0.9, 2.6), target=(0, 0, 0), light=(-0.4, 0.6, 0.7), size=SIZE, with_coverage=True)
    ref, c_ref = render(high, mode="phong", **kw)
    mapped, c_map = render(files["glb"], mode="normal", normal_map=files["normal"], **kw)
    plain, c_plain = render(files["glb"], mode="phong", **kw)
    both = c_ref & c_map
    assert both.mean() > 0.4
    p_map, p_plain = psnr(mapped, ref, both), psnr(plain, ref, c_ref & c_plain)
    print(f"sphere: normal-mapped low {p_map:.2f} dB, low without the map {p_plain:.2f} dB")
    assert p_map > 28.0
    assert p_map > p_plain + 4.0


def test_pom_beats_normal_mapping_at_grazing_view(plate):
    high, files = plate
    th = np.radians(70)  # 70 degrees from the normal
    target = np.array([0.5, 0.5, 0.0])
    kw = dict(eye=target + 1.2 * np.array([0.15, -np.sin(th), np.cos(th)]), target=target, up=(0, 0, 1),
              light=(0.5, -0.3, 0.8), albedo="checker", fov=25, size=SIZE, with_coverage=True)
    ref, c_ref = render(high, mode="phong", **kw)
    err = {}
    for mode in ("normal", "parallax", "pom"):
        img, cov = plate_render(files, mode, **kw)
        err[mode] = rmse(img, ref, c_ref & cov)
    print("plate at 70 degrees, RMSE vs the real heightfield:", {k: round(v, 2) for k, v in err.items()})
    assert err["pom"] < 0.25 * err["normal"]
    assert err["pom"] < err["parallax"] < err["normal"]


def test_mirrored_uvs_shade_like_high(tmp_path):
    """Left and right halves share one UV chart, mirrored: the right half has w = -1."""
    def field(x, y, amp=0.04):
        k = 2 * np.pi
        h = amp * np.cos(k * (x - 0.5)) * np.sin(1.5 * k * y)
        hx = -amp * k * np.sin(k * (x - 0.5)) * np.sin(1.5 * k * y)
        hy = amp * 1.5 * k * np.cos(k * (x - 0.5)) * np.cos(1.5 * k * y)
        return h, hx, hy

    high = heightfield_mesh(201, field)
    g = flat_grid(3)
    x, y = np.asarray(g.vertices)[:, 0], np.asarray(g.vertices)[:, 1]
    low = flat_grid(3, uv=np.column_stack([np.where(x <= 0.5, 2 * x, 2 * (1 - x)), y]))
    res = meshbake.bake(high, low, size=256, samples=4, maps=("normal",))
    assert (res.tangents[:, 3] < 0).any() and (res.tangents[:, 3] > 0).any()
    files = res.save(tmp_path, "mirror")
    # The mirrored half faces the camera.
    kw = dict(eye=(1.25, 0.2, 0.9), target=(0.75, 0.5, 0), up=(0, 0, 1), light=(0.6, 0.2, 0.75), size=SIZE,
              with_coverage=True)
    ref, c_ref = render(high, mode="phong", **kw)
    img, c_img = render(files["glb"], mode="normal", normal_map=files["normal"], **kw)
    right = np.asarray(low.faces)[np.asarray(low.vertices)[low.faces].mean(1)[:, 0] > 0.5]
    _, c_right = render(trimesh.Trimesh(low.vertices, right, process=False), mode="phong", **kw)
    mirrored = c_ref & c_img & c_right
    assert mirrored.mean() > 0.3
    frames = prepare(files["glb"]).tangents.copy()
    frames[:, 3] = 1.0  # what a viewer that ignores the handedness would do
    wrong, _ = render(files["glb"], mode="normal", normal_map=files["normal"], tangents=frames, **kw)
    p_ok, p_wrong = psnr(img, ref, mirrored), psnr(wrong, ref, mirrored)
    print(f"mirrored half: {p_ok:.2f} dB (handedness ignored: {p_wrong:.2f} dB)")
    assert p_ok > 35.0 and p_ok > p_wrong + 10.0


def test_displacement_changes_silhouette(sphere):
    high, files = sphere
    kw = dict(eye=(0.4, 2.9, 1.3), target=(0, 0, 0), light=(0.3, 0.8, 0.5), size=SIZE, with_coverage=True)
    _, c_high = render(high, mode="phong", **kw)
    _, c_low = render(files["glb"], mode="normal", normal_map=files["normal"], height_map=files["height"], **kw)
    _, c_disp = render(files["glb"], mode="displacement", normal_map=files["normal"],
                       height_map=files["height"], **kw)

    def iou(a, b):
        return (a & b).sum() / (a | b).sum()

    changed = (c_low ^ c_disp).sum()
    print(f"silhouette: {changed} pixels changed; IoU with the high {iou(c_low, c_high):.4f} (normal) -> "
          f"{iou(c_disp, c_high):.4f} (displacement)")
    assert changed > 300
    assert 1 - iou(c_disp, c_high) < 0.5 * (1 - iou(c_low, c_high))


def test_bump_agrees_with_height2normal():
    w = 256
    u, v = texel_uv(w, w)
    h, _, _ = bumps(u, v)
    lo, hi = float(h.min()), float(h.max())
    h01 = (h - lo) / (hi - lo)
    normals = meshbake.height_to_normal(h01, strength=(hi - lo) * w / 2)  # true slope for a unit square
    rgb8 = np.round((normals * 0.5 + 0.5) * 255) / 255
    kw = dict(eye=(0.8, -0.4, 1.3), target=(0.5, 0.5, 0), up=(0, 0, 1), light=(0.5, -0.3, 0.8), size=SIZE,
              with_coverage=True)
    bump, c1 = render(flat_grid(2), mode="bump", height_map=h01, height_range=(lo, hi), **kw)
    mapped, c2 = render(flat_grid(2), mode="normal", normal_map=rgb8, **kw)
    flat, _ = render(flat_grid(2), mode="phong", **kw)
    p, p_flat = psnr(bump, mapped, c1 & c2), psnr(bump, flat, c1 & c2)
    print(f"bump vs normal(height2normal): {p:.2f} dB (vs no detail: {p_flat:.2f} dB)")
    assert p > 45.0 and p_flat < 30.0


# --- inputs ---------------------------------------------------------------------------------------

def test_glb_tangents_and_embedded_texture_are_used(sphere):
    from meshbake.io.gltf import read_glb

    _, files = sphere
    s = prepare(files["glb"])
    assert np.allclose(s.tangents, read_glb(files["glb"])["TANGENT"], atol=1e-6)
    assert s.normal_map is not None and "embedded" in s.normal_map.name
    obj = prepare(flat_grid(3, uv=np.asarray(flat_grid(3).vertices)[:, 1::-1].copy()))  # u = y: w = -1
    assert np.allclose(obj.tangents[:, 3], -1)


def test_height_units(plate, tmp_path):
    _, files = plate
    from meshbake.io.png import read_png, write_png

    text = read_png(files["height"])[1]["text"]
    lo, hi = float(text["meshbake:height_min"]), float(text["meshbake:height_max"])
    s = prepare(files["glb"], height_map=files["height"])
    assert s.height_scale == pytest.approx(hi - lo) and s.height_mid == pytest.approx(-lo / (hi - lo))
    assert s.uv_scale == pytest.approx((1.0, 1.0))
    assert prepare(files["glb"], height_map=files["height"], height_scale=0.5).height_scale == 0.5
    write_png(tmp_path / "plain.png", np.linspace(0, 1, 64)[None].repeat(8, 0), bit_depth=16)
    s = prepare(trimesh.Trimesh(np.asarray(flat_grid(2).vertices) * 2, flat_grid(2).faces, process=False,
                                visual=flat_grid(2).visual), height_map=tmp_path / "plain.png")
    assert s.uv_scale == pytest.approx((2.0, 2.0))
    assert s.height_scale == pytest.approx(WELSH_SCALE * 2.0) and s.height_mid == 0.5  # Welsh: s = 0.04, b = -0.02


def test_compare_grid_labels_missing_techniques(plate):
    _, files = plate
    img = render(files["glb"], mode="compare", normal_map=files["normal"], size=(300, 200))
    assert img.shape == (200, 300, 3)
    cells = [img[r * 100:(r + 1) * 100, c * 100:(c + 1) * 100] for r in range(2) for c in range(3)]
    assert cells[0][20:].std() > 5 and cells[2][20:].std() > 5  # phong and normal drawn
    for i in (1, 3, 4, 5):  # bump, parallax, pom, displacement need the height map: labels only
        cell = cells[i]
        assert (cell[:20] > 200).any() and (cell[20:45] == R.BACKGROUND_RGB).all() and (cell[45:65] > 120).any()


# --- errors ---------------------------------------------------------------------------------------

def test_import_does_not_need_gl():
    code = "import sys, meshbake, meshbake.preview; assert 'moderngl' not in sys.modules"
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0


def test_no_opengl_library_error(monkeypatch):
    def broken(backend):
        raise RuntimeError("eglGetDisplay failed")

    monkeypatch.setattr(R, "_CONTEXT", None)
    monkeypatch.setattr(R, "create_context", broken)
    with pytest.raises(MeshbakeError, match=r"^OpenGL is not available \(egl backend: eglGetDisplay failed\)"):
        render(flat_grid(2), mode="phong", size=(8, 8))


def test_library_input_errors(plate, tmp_path):
    _, files = plate
    bare = trimesh.Trimesh(flat_grid(2).vertices, flat_grid(2).faces, process=False)
    with pytest.raises(InputError, match="has no UVs, which --mode normal needs"):
        render(bare, mode="normal", normal_map=files["normal"], size=(8, 8))
    with pytest.raises(InputError, match="needs a height map"):
        render(files["glb"], mode="pom", size=(8, 8))
    with pytest.raises(InputError, match="no such file"):
        render(files["glb"], mode="normal", normal_map=tmp_path / "nope.png", size=(8, 8))
    with pytest.raises(UsageError, match="unknown mode"):
        render(files["glb"], mode="shiny", size=(8, 8))


def test_cli_renders_png(plate, tmp_path):
    _, files = plate
    out = tmp_path / "shot.png"
    proc = run_cli("preview", files["glb"], "--height-map", files["height"], "--mode", "pom", "--albedo",
                   "checker", "--out", out, "--size", "96x64", "--eye", "0.5,-1,1", "--target", "0.5,0.5,0",
                   "--light", "0,0,1", "--up", "0,0,1", "--height-scale", "0.1")
    assert proc.returncode == 0, proc.stderr
    from meshbake.io.png import read_png

    img, _ = read_png(out)
    assert img.shape == (64, 96, 3) and img.std() > 0.05


NO_GL = ("import meshbake.preview.renderer as r\n"
         "def _no_gl(backend):\n    raise RuntimeError('no EGL display')\n"
         "r.create_context = _no_gl\n")


def test_cli_errors(plate, tmp_path, monkeypatch, child_patch):
    _, files = plate
    (tmp_path / "bad.png").write_bytes(b"\x89PNG\r\n\x1a\n not really")
    bare = tmp_path / "bare.ply"
    trimesh.Trimesh(flat_grid(2).vertices, flat_grid(2).faces, process=False).export(bare)
    out = tmp_path / "o.png"
    cases = [
        (("--normal-map", tmp_path / "missing.png", "--out", out), {}, 1, ("missing.png", "no such file")),
        (("--normal-map", tmp_path / "bad.png", "--out", out), {}, 1, ("bad.png", "not a decodable image")),
        (("--mode", "pom", "--out", out), {}, 1, ("needs a height map",)),
        (("--mode", "normal", "--out", out), child_patch(NO_GL), 1, ("OpenGL is not available",)),
        (("--window",), {"DISPLAY": "", "WAYLAND_DISPLAY": ""}, 1,
         ("no display available for --window; use -o FILE.png to render headless",)),
        (("--eye", "1,2", "--out", out), {}, 2, ("--eye", "X,Y,Z")),
        ((), {}, 2, ("-o FILE.png",)),
    ]
    for args, env, code, needles in cases:
        if "PYTHONPATH" in env:  # the GL context is made once per process: a new process without GL
            assert_one_line_error(run_cli_process("preview", files["glb"], *args, env=env), code, *needles)
            continue
        with monkeypatch.context() as m:  # the display is looked for on each --window: this process will do
            for key, value in env.items():
                m.setenv(key, value)
            assert_one_line_error(run_cli("preview", files["glb"], *args), code, *needles)
    assert_one_line_error(run_cli("preview", bare, "--mode", "normal", "--normal-map", files["normal"],
                                  "--out", out), 1, "bare.ply", "has no UVs")
    assert not out.exists()


@pytest.mark.parametrize("mode", [m for m in MODES if m != "compare"])
def test_ao_map_multiplies_the_ambient_term(mode):
    """Lit from below, the floor gets only ambient light: the AO map scales it, in every technique."""
    ao = np.ones((64, 64))
    ao[:, :32] = 0.25  # left half (u < 0.5) occluded
    flat_normal = np.tile([0.5, 0.5, 1.0], (64, 64, 1))
    kw = dict(mode=mode, albedo=np.ones((8, 8, 3)), eye=(0.5, 0.5, 1.5), target=(0.5, 0.5, 0), light=(0, 0, -1),
              size=(64, 64), normal_map=flat_normal, height_map=np.full((64, 64), 0.5), height_range=(0.0, 0.0))
    plain = render(flat_grid(2), **kw).astype(float)
    shaded = render(flat_grid(2), ao_map=ao, **kw).astype(float)
    left, right = (slice(24, 40), slice(20, 28)), (slice(24, 40), slice(36, 44))
    assert plain[left].mean() > 20  # the ambient term is visible at all
    np.testing.assert_allclose(shaded[right], plain[right], atol=1)
    np.testing.assert_allclose(shaded[left], 0.25 * plain[left], atol=1.5)


def test_glb_occlusion_texture_is_used(tmp_path):
    low = flat_grid(2)
    wall = trimesh.Trimesh([[0, -0.5, 0], [0, 1.5, 0], [0, 1.5, 0.5], [0, -0.5, 0.5]], [[0, 1, 2], [0, 2, 3]])
    high = trimesh.util.concatenate([trimesh.Trimesh(low.vertices, low.faces, process=False), wall])
    files = meshbake.bake(high, low, size=32, samples=1, maps=["ao"], ray_distance=0.1, ao_rays=32).save(tmp_path, "f")
    kw = dict(mode="phong", eye=(0.5, 0.5, 1.5), target=(0.5, 0.5, 0), light=(0, 0, -1), size=(64, 64))
    from_glb = render(files["glb"], **kw)
    from_png = render(flat_grid(2), ao_map=files["ao"], **kw)
    without = render(flat_grid(2), **kw)
    np.testing.assert_array_equal(from_glb, from_png)
    assert from_glb[32, 12].mean() < without[32, 12].mean() - 3  # darker next to the wall (u near 0)
    with pytest.raises(InputError, match="no UVs"):
        render(trimesh.creation.box(), ao_map=files["ao"], **kw)


def test_cli_writes_where_o_says(plate, tmp_path):
    _, files = plate
    out = tmp_path / "deep" / "er" / "shot.png"
    proc = run_cli("preview", files["glb"], "-o", out, "--size", "24x16")
    assert proc.returncode == 0, proc.stderr
    from meshbake.io.png import read_png

    assert read_png(out)[0].shape == (16, 24, 3)
    assert sorted(p.name for p in tmp_path.rglob("*") if p.is_file()) == ["shot.png"]
    assert_one_line_error(run_cli("preview", files["glb"], "-o", tmp_path / "shot.jpg"), 2, "shot.jpg", ".png")


def test_cli_without_the_preview_extra(plate, tmp_path, child_patch, monkeypatch):
    _, files = plate
    no_gl = child_patch("import sys\nsys.modules['moderngl'] = None  # as if the preview extra were not installed\n")
    with monkeypatch.context() as m:  # in this process (moderngl cached here would render: a failure, not a pass)
        m.setitem(sys.modules, "moderngl", None)
        proc = run_cli("preview", files["glb"], "-o", tmp_path / "p.png")
    assert_one_line_error(proc, 1, "meshbake preview needs the preview extra: pip install 'meshbake[preview]'")
    assert not (tmp_path / "p.png").exists()
    heightfield_mesh(20).export(tmp_path / "p_high.ply")
    flat_grid(2).export(tmp_path / "p_low.obj")
    bake = run_cli("bake", tmp_path / "p_high.ply", tmp_path / "p_low.obj", "-o", tmp_path / "maps", "--size", "16",
                   env=no_gl)  # the rest needs no GL
    assert bake.returncode == 0, bake.stderr
    assert (tmp_path / "maps" / "p_normal.png").is_file()
