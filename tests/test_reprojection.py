"""Re-projection: a textured mesh baked onto itself with other UVs gives back its own textures.

Ground truth is made here, not by meshbake: the high is a torus patch with parametric UVs and an
analytic colour texture g(u, v) (written to a PNG); the low is the same triangles re-unwrapped by
xatlas. A texel centre of the low (found by the test's own point-in-triangle search, analytic.py)
lies on low face f at barycentrics b; the triangles are the same, so the surface point's source UV
is b times the high's UVs of face f, and the truth is g there. A two-sided card (both sides at the
same place, each side its own colours) is the case rays cannot tell apart.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from analytic import texel_owners, texel_uv
from helpers import run_cli

import meshbake
from meshbake.baking.coincident import match_faces
from meshbake.io.export import write_mesh
from meshbake.io.png import encode_png, read_png

SIZE = 128
TEX = 256


def srgb_to_linear(c):
    """IEC 61966-2-1, written here."""
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(c):
    c = np.clip(c, 0, 1)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)


def g(u, v):
    """A smooth colour texture (sRGB values), periodic over the unit square."""
    tau = 2 * np.pi
    return np.stack([0.5 + 0.3 * np.sin(tau * 2 * u), 0.5 + 0.3 * np.cos(tau * 2 * v),
                     0.5 + 0.2 * np.sin(tau * (u + v))], axis=-1)


def torus_patch(nu=40, nv=28, big=1.0, small=0.4):
    """Half a torus, 2,106 triangles, UV = its two angles scaled into [0, 1]; exact normals."""
    a, b = np.meshgrid(np.linspace(0, np.pi, nu), np.linspace(-0.6 * np.pi, 0.6 * np.pi, nv), indexing="ij")
    p = np.stack([(big + small * np.cos(b)) * np.cos(a), (big + small * np.cos(b)) * np.sin(a),
                  small * np.sin(b)], -1).reshape(-1, 3)
    n = np.stack([np.cos(b) * np.cos(a), np.cos(b) * np.sin(a), np.sin(b)], -1).reshape(-1, 3)
    uv = np.column_stack([(a / np.pi).ravel(), ((b + 0.6 * np.pi) / (1.2 * np.pi)).ravel()])
    q = (np.arange(nu - 1)[:, None] * nv + np.arange(nv - 1)[None]).ravel()
    faces = np.concatenate([np.stack([q, q + nv, q + nv + 1], -1), np.stack([q, q + nv + 1, q + 1], -1)])
    return p, n, uv, faces


def write_textured_obj(folder, p, n, uv, faces, texture):
    (folder / "tex.png").write_bytes(encode_png(texture, bit_depth=8))
    (folder / "src.mtl").write_text("newmtl paint\nKd 1 1 1\nmap_Kd tex.png\n")
    lines = (["mtllib src.mtl"] + [f"v {x:.9f} {y:.9f} {z:.9f}" for x, y, z in p]
             + [f"vt {s:.9f} {t:.9f}" for s, t in uv] + [f"vn {x:.9f} {y:.9f} {z:.9f}" for x, y, z in n]
             + ["usemtl paint"] + ["f " + " ".join(f"{k}/{k}/{k}" for k in f) for f in faces + 1])
    (folder / "src.obj").write_text("\n".join(lines) + "\n")
    return folder / "src.obj"


def texture_of(fn):
    u, v = texel_uv(TEX, TEX)
    return fn(u, v)


@pytest.fixture(scope="module")
def torus(tmp_path_factory):
    """(source OBJ path, its UVs, the re-unwrapped low (same triangles, xatlas UVs), its OBJ path)."""
    folder = tmp_path_factory.mktemp("reproject")
    p, n, uv, faces = torus_patch()
    src = write_textured_obj(folder, p, n, uv, faces, texture_of(g))
    low = meshbake.unwrap(trimesh.Trimesh(p, faces, vertex_normals=n, process=False), size=(SIZE, SIZE), padding=4)
    return src, uv, faces, low, write_mesh(folder / "target.obj", low)


def interior(idx, size):
    """Of the texels ``idx`` (flat), those whose 8 neighbours are all covered too (away from chart borders)."""
    cov = np.zeros(size * size, bool)
    cov[idx] = True
    cov = cov.reshape(size, size)
    inner = cov.copy()
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            inner &= np.roll(np.roll(cov, dr, 0), dc, 1)
    return inner.ravel()[idx]


def truth_at_texels(low, src_uv, src_faces, size, fn=g):
    """(texels, interior mask, sRGB truth (N, 3)): fn at the source UV of each low texel centre's surface point."""
    idx, owner, bary = texel_owners(np.asarray(low.visual.uv), low.faces, size, size)
    suv = np.einsum("nk,nkc->nc", bary, np.asarray(src_uv)[np.asarray(src_faces)[owner]])
    return idx, interior(idx, size), fn(suv[:, 0], suv[:, 1])


def colour_error(baked_linear, idx, truth):
    """Per-texel max-channel error in 1/255 of sRGB, the baked colour rounded as its PNG holds it."""
    baked = np.round(linear_to_srgb(baked_linear.reshape(-1, baked_linear.shape[-1])[idx, :3]) * 255)
    return np.abs(baked - truth * 255).max(axis=1)


@pytest.mark.parametrize("reproject", ["auto", "off"])
def test_reunwrapped_mesh_gets_its_own_texture_back(torus, reproject):
    """Both ways: the coincident faces' own hits (auto) and rays with the auto distance (off)."""
    src, uv, faces, low, _ = torus
    result = meshbake.bake(src, low, size=SIZE, samples=4, maps="base-color,normal", padding=2,
                           reproject=reproject)
    idx, inner, truth = truth_at_texels(low, uv, faces, SIZE)
    err = colour_error(result.maps["base_color"], idx, truth)[inner]
    assert inner.sum() > 4000
    assert err.mean() < 1.5 and np.quantile(err, 0.99) < 4, (err.mean(), np.quantile(err, 0.99))
    # A mesh baked onto itself: its normal map is flat.
    nz = result.maps["normal"].reshape(-1, 3)[idx, 2]
    assert np.degrees(np.arccos(np.clip(nz, -1, 1))).max() < 0.05
    r = result.report
    assert r["misses"] == 0 and r["hit_fraction"] == 1.0
    if reproject == "auto":
        assert r["ray_distance_source"] == "coincident" and r["coincident_faces"] == 1.0 and r["rays"] == 0
    else:
        assert r["ray_distance_source"] == "auto" and r["coincident_faces"] == 0.0 and r["rays"] > 0


def test_texel_centres_are_exact(torus):
    """One sample per texel, at its centre: the bake reads the texture at exactly the truth's UV."""
    src, uv, faces, low, _ = torus
    result = meshbake.bake(src, low, size=SIZE, samples=1, maps="base-color", padding=0)
    idx, owner, bary = texel_owners(np.asarray(low.visual.uv), low.faces, SIZE, SIZE)
    suv = np.einsum("nk,nkc->nc", bary, uv[faces[owner]])
    # The PNG's own texels, bilinear in linear light (texel centres at (i + 0.5) / TEX, repeat wrap).
    tex = srgb_to_linear(np.round(texture_of(g) * 255) / 255)
    x, y = suv[:, 0] * TEX - 0.5, (1 - suv[:, 1]) * TEX - 0.5
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]

    def at(r, c):
        return tex[r % TEX, c % TEX]

    want = ((1 - fx) * (1 - fy) * at(y0, x0) + fx * (1 - fy) * at(y0, x0 + 1) + (1 - fx) * fy * at(y0 + 1, x0)
            + fx * fy * at(y0 + 1, x0 + 1))
    got = result.maps["base_color"].reshape(-1, 4)[idx, :3]
    assert np.abs(got - want).max() < 1e-4  # every texel, chart borders included


def two_sided_card(folder, n=8):
    """A unit square with its back as its own faces at the same place (reversed winding), front in the left
    half of the texture (reddish), back in the right half (bluish)."""
    x, y = np.meshgrid(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1), indexing="ij")
    p = np.stack([x, y, 0 * x], -1).reshape(-1, 3)
    uv = np.stack([0.02 + 0.46 * x, 0.02 + 0.96 * y], -1).reshape(-1, 2)
    q = (np.arange(n)[:, None] * (n + 1) + np.arange(n)[None]).ravel()
    front = np.concatenate([np.stack([q, q + n + 1, q + n + 2], -1), np.stack([q, q + n + 2, q + 1], -1)])
    m = len(p)
    normals = np.concatenate([np.tile([0, 0, 1.0], (m, 1)), np.tile([0, 0, -1.0], (m, 1))])
    faces = np.concatenate([front, front[:, ::-1] + m])
    uvs = np.concatenate([uv, uv + [0.5, 0]])
    path = write_textured_obj(folder, np.concatenate([p, p]), normals, uvs, faces, texture_of(card_colour))
    return path, uvs, faces


def card_colour(u, v):
    tau = 2 * np.pi
    left = np.stack([0.8 + 0.1 * np.sin(tau * 4 * u), 0.2 + 0 * u, 0.2 + 0.1 * np.cos(tau * 3 * v)], -1)
    right = np.stack([0.1 + 0 * u, 0.3 + 0.1 * np.sin(tau * 4 * v), 0.8 + 0 * u], -1)
    return np.where((u < 0.5)[..., None], left, right)


def test_two_sided_card_keeps_each_side(tmp_path):
    """Front and back share every point: only the coincident faces' own hits tell the sides apart."""
    src, uv, faces = two_sided_card(tmp_path)
    high = meshbake.load_mesh(src)
    low = meshbake.unwrap(trimesh.Trimesh(high.vertices, high.faces, vertex_normals=high.vertex_normals,
                                          process=False), size=(64, 64), padding=4)
    result = meshbake.bake(src, low, size=64, samples=1, maps="base-color,normal", padding=0)
    idx, _, truth = truth_at_texels(low, np.asarray(high.visual.uv), high.faces, 64, card_colour)
    err = colour_error(result.maps["base_color"], idx, truth)
    assert err.max() <= 1.0, err.max()
    assert np.allclose(result.maps["normal"].reshape(-1, 3)[idx], [0, 0, 1], atol=1e-5)
    assert result.report["coincident_faces"] == 1.0


def test_match_faces_rule():
    """Same corners in the same winding (any rotation) within 1e-5 of the size; reversed winding,
    moved corners and absent triangles do not match."""
    rng = np.random.default_rng(3)
    high_v = rng.random((30, 3))
    high_f = np.arange(28)[:, None] + np.arange(3)  # a strip: every triangle once...
    high_f = np.concatenate([high_f, high_f[5:6]])  # ...but face 5 twice (a duplicated layer)
    pick = np.arange(len(high_f))
    rolled = np.stack([np.roll(f, k) for f, k in zip(high_f, pick % 3)])  # rotated corners
    split = np.arange(3 * len(rolled))  # every corner its own vertex, as after a re-unwrap
    # Moved within the tolerance, as another file's rounding moves them (split copies of a vertex alike).
    low_v = (high_v + 1e-7 * rng.standard_normal(high_v.shape))[rolled.ravel()]
    low_f = split.reshape(-1, 3).copy()
    low_f[0] = low_f[0, ::-1]  # reversed: the back of face 0
    low_v[3 * 1] += 0.01  # face 1 moved (a LOD's corner)
    found = match_faces(low_v, low_f, high_v, high_f)
    want = pick.copy()
    want[:2] = -1
    want[-1] = 5  # the duplicate matches the first of the two
    assert np.array_equal(found.face, want)
    # The corner map sends a low corner to the high corner at the same place.
    on = found.face >= 0
    hv = high_v[high_f[found.face[on]]]
    lv = low_v[low_f[on]]
    assert np.abs(np.take_along_axis(hv, found.corner[on][..., None].astype(int), axis=1) - lv).max() < 1e-5
    assert match_faces(high_v + 1.0, high_f, high_v, high_f) is None  # nothing in place


def test_cli_bakes_source_onto_target(torus, tmp_path):
    """meshbake bake SOURCE TARGET --maps ...: no ray distance, no tuning."""
    src, uv, faces, low, target = torus
    out = tmp_path / "out"
    proc = run_cli("bake", src, target, "--maps", "base-color,normal", "--size", "64", "-o", out)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(next(out.glob("*report*.json")).read_text())
    assert report["ray_distance_source"] == "coincident" and report["misses"] == 0
    img, _ = read_png(next(out.glob("*_base_color.png")))
    loaded = meshbake.load_mesh(target)
    idx, inner, truth = truth_at_texels(loaded, uv, faces, 64)
    err = np.abs(img.reshape(-1, img.shape[-1])[idx, :3] * 255 - truth * 255).max(1)[inner]
    assert err.mean() < 1.5


def test_rendered_low_with_its_base_colour_looks_like_the_high(torus, tmp_path):
    """meshbake's preview, same camera: the high with its own texture against the low with its baked
    base colour (and against the low untextured)."""
    from meshbake.core.errors import MeshbakeError
    from meshbake.preview import render
    from meshbake.preview.renderer import get_context

    try:
        get_context()
    except MeshbakeError as exc:
        pytest.skip(str(exc))
    src, _, _, low, _ = torus
    files = meshbake.bake(src, low, size=256, samples=4, maps="base-color", padding=8).save(tmp_path, "torus")
    kw = dict(mode="phong", eye=(0.4, -2.6, 2.2), target=(0.0, 0.6, 0.0), size=(192, 192), with_coverage=True)
    ref, c_ref = render(src, albedo=src.parent / "tex.png", **kw)
    baked, c_baked = render(files["glb"], albedo=files["base_color"], **kw)
    plain, _ = render(files["glb"], **kw)
    mask = c_ref | c_baked
    assert c_ref.mean() > 0.2 and (c_ref == c_baked).mean() > 0.999

    def rmse(img):
        return float(np.sqrt(np.mean((img.astype(np.float64) - ref.astype(np.float64))[mask] ** 2)))

    e_baked, e_plain = rmse(baked), rmse(plain)
    print(f"torus render RMSE vs the high: baked base colour {e_baked:.2f}, untextured {e_plain:.2f} (of 255)")
    assert e_baked < 2.0 and e_baked < 0.1 * e_plain, (e_baked, e_plain)
