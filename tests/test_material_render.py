"""A real textured asset re-baked onto new UVs renders like the original: in meshbake's preview and in three.js.

The asset is Khronos' NormalTangentTest (tests/data, CC0): base colour, an ORM texture (occlusion,
roughness, metallic) and a normal texture, 2048^2 each, on a plate of bumps. The low is the same
triangles unwrapped anew by xatlas, so every texture must be transferred through the hits; the
GLB meshbake writes carries the baked base colour, ORM and normal map. The ground truth is the
original GLB drawn by the same renderer with the same camera and light: nothing meshbake baked.
"""

from __future__ import annotations

import base64
import json
from pathlib import Path

import numpy as np
import pytest
from helpers import CHROMIUM, shot

import meshbake

ASSET = Path(__file__).parent / "data" / "NormalTangentTest.glb"
VENDOR = Path(meshbake.__file__).parent / "report" / "vendor"
MAPS = "base-color,metallic-roughness,occlusion-texture,normal"


@pytest.fixture
def rebaked(tmp_path):
    out = tmp_path / "rebaked"
    low = meshbake.unwrap(meshbake.load_mesh(ASSET), size=(256, 256), padding=4)
    result = meshbake.bake(ASSET, low, size=256, samples=4, maps=MAPS, padding=8)
    assert result.report["high_normal_texture"] == "used"
    return result.save(out, "plate")


# Four views in one page: the original asset, the re-baked low, the re-baked low with a plain
# material (what the transfer is for) and without its normal map (what the normal texture's transfer is for). One renderer, camera and light; the page says when it is drawn.
PAGE = """<!doctype html><html><body style="margin:0;background:#f0f">
<canvas id="c" width="1024" height="256" style="display:block"></canvas>
<script src="{three}"></script><script src="{loader}"></script><script src="glbs.js"></script>
<script>
function bytes(b64) {{ var s = atob(b64), a = new Uint8Array(s.length);
  for (var i = 0; i < s.length; i++) a[i] = s.charCodeAt(i); return a.buffer; }}
var r = new THREE.WebGLRenderer({{canvas: document.getElementById("c"), antialias: false, preserveDrawingBuffer: true}});
r.setPixelRatio(1); r.outputEncoding = THREE.sRGBEncoding; r.setScissorTest(true);
var cam = new THREE.PerspectiveCamera(40, 1, 0.05, 50);
cam.position.set(0.35, -0.5, 3.4); cam.lookAt(0, -0.12, 0.03);
function scene(root) {{ var s = new THREE.Scene(), d = new THREE.DirectionalLight(0xffffff, 0.9);
  d.position.set(-0.5, 0.6, 0.8); s.add(d); s.add(new THREE.AmbientLight(0xffffff, 0.35)); s.add(root); return s; }}
// Images through <img> (TextureLoader): ImageBitmap decoding runs outside headless Chromium's virtual time.
window.createImageBitmap = undefined;
var loader = new THREE.GLTFLoader();
loader.parse(bytes(GLBS.high), "", function (h) {{
  loader.parse(bytes(GLBS.low), "", function (l) {{
    loader.parse(bytes(GLBS.low), "", function (p) {{
     loader.parse(bytes(GLBS.low), "", function (n) {{
      p.scene.traverse(function (o) {{ if (o.isMesh) o.material = new THREE.MeshStandardMaterial(
        {{color: 0xffffff, roughness: 1, metalness: 0, side: THREE.DoubleSide}}); }});
      n.scene.traverse(function (o) {{ if (o.isMesh) {{ o.material.normalMap = null; o.material.needsUpdate = true; }} }});
      [h.scene, l.scene, p.scene, n.scene].forEach(function (root, i) {{
        r.setViewport(256 * i, 0, 256, 256); r.setScissor(256 * i, 0, 256, 256);
        r.setClearColor(0xff00ff, 1); r.render(scene(root), cam); }});
      document.title = "drawn";
     }});
    }});
  }});
}}, function (e) {{ console.error("JSERROR " + e); }});
</script></body></html>"""


def three_js_figures(rebaked, tmp_path):
    glbs = {"high": base64.b64encode(ASSET.read_bytes()).decode(),
            "low": base64.b64encode(Path(rebaked["glb"]).read_bytes()).decode()}
    (tmp_path / "glbs.js").write_text("var GLBS = " + json.dumps(glbs) + ";")
    page = tmp_path / "page.html"
    page.write_text(PAGE.format(three=(VENDOR / "three.min.js").as_uri(), loader=(VENDOR / "GLTFLoader.js").as_uri()))
    views = shot(tmp_path, page.as_uri(), size=(1024, 256))
    high, low, plain, flat = (views[:, 256 * i:256 * (i + 1)].astype(np.float64) for i in range(4))
    cover = [np.abs(im - (255, 0, 255)).sum(-1) > 24 for im in (high, low, plain)]  # not the magenta clear colour
    assert 0.3 < cover[0].mean() < 0.95, "the plate fills a good part of the view"
    assert (cover[0] == cover[1]).mean() > 0.99  # the same silhouette
    inside = cover[0] & cover[1] & cover[2]

    def rmse(img):
        return float(np.sqrt(np.mean((img - high)[inside] ** 2)))

    e_low, e_plain, e_flat = rmse(low), rmse(plain), rmse(flat)
    print(f"three.js, NormalTangentTest re-baked onto new UVs: RMSE vs the original {e_low:.2f} (of 255), "
          f"untextured low {e_plain:.2f}, without its normal map {e_flat:.2f}")
    assert e_low < 6.0 and e_low < 0.1 * e_plain and e_low < 0.6 * e_flat, (e_low, e_plain, e_flat)
    return None


def preview_figures(rebaked):
    """meshbake's own preview (OpenGL, phong with the albedo): the original with its base colour
    texture against the re-baked low with its baked base colour, the same camera."""
    from meshbake.core.errors import MeshbakeError
    from meshbake.io.png_read import read_png_bytes
    from meshbake.io.surface import surface_of
    from meshbake.preview import render
    from meshbake.preview.renderer import get_context

    try:
        get_context()
    except MeshbakeError as exc:
        return str(exc)
    albedo = read_png_bytes(surface_of(meshbake.load_mesh(ASSET)).materials[0].texture_source.read())[0]
    kw = dict(mode="phong", eye=(0.35, -0.5, 3.4), target=(0.0, -0.12, 0.03), size=(192, 192), with_coverage=True)
    ref, c_ref = render(ASSET, albedo=albedo[..., :3], **kw)
    baked, c_baked = render(rebaked["glb"], albedo=rebaked["base_color"], **kw)
    plain, _ = render(rebaked["glb"], **kw)
    inside = c_ref & c_baked
    assert c_ref.mean() > 0.3 and (c_ref == c_baked).mean() > 0.99

    def rmse(img):
        return float(np.sqrt(np.mean((img.astype(np.float64) - ref.astype(np.float64))[inside] ** 2)))

    e_baked, e_plain = rmse(baked), rmse(plain)
    print(f"preview, NormalTangentTest re-baked onto new UVs: RMSE vs the original {e_baked:.2f}, "
          f"untextured {e_plain:.2f} (of 255)")
    # measured 6.2 against 27.3: the 256^2 bake holds less detail than the 2048^2 texture drawn directly
    assert e_baked < 8.0 and e_baked < 0.3 * e_plain, (e_baked, e_plain)
    return None


def test_the_rebaked_low_draws_like_the_textured_high_in_three_js_and_the_preview(rebaked, tmp_path):
    """One test, so the one bake serves both renderers whichever test worker runs it."""
    skipped = [why for why in (preview_figures(rebaked),
                               three_js_figures(rebaked, tmp_path) if CHROMIUM else "no chromium installed") if why]
    if skipped:
        pytest.skip("; ".join(skipped))
