"""Bake accuracy against closed-form ground truth (issue 2's targets)."""

from __future__ import annotations

import numpy as np
import pytest
from analytic import (
    angle_deg,
    bumps,
    decode_baked,
    decode_rgb,
    decode_tangent_space,
    field_normal,
    flat_grid,
    glb_texel_frames,
    heightfield_mesh,
    smooth_sphere,
    swirled_grid,
    texel_uv,
    unit,
)

import meshbake
from meshbake.io.gltf import read_glb
from meshbake.io.png import read_png

SIZE = 256


@pytest.fixture(scope="module")
def high_field():
    return heightfield_mesh(300)


def true_field_normal(width, height):
    U, V = texel_uv(width, height)
    _, hx, hy = bumps(U, V)
    return unit(np.dstack([-hx, -hy, np.ones_like(U)]))


def test_flat_quad_heightfield_object_and_tangent(high_field, tmp_path):
    result = meshbake.bake(high_field, flat_grid(2), size=SIZE, samples=4,
                           maps=("normal", "object_normal", "height"))
    assert result.report["hit_fraction"] >= 0.999
    truth = true_field_normal(SIZE, SIZE)
    files = result.save(tmp_path, stem="flat")
    obj, info = read_png(files["object_normal"])
    assert info["bit_depth"] == 8
    err = angle_deg(decode_rgb(obj), truth)
    assert err.mean() < 0.25 and np.percentile(err, 99) < 0.5
    ts, _ = read_png(files["normal"])
    err = angle_deg(decode_rgb(ts), truth)  # T = +x, B = +y, N = +z on this quad
    assert err.mean() < 0.3 and np.percentile(err, 99) < 0.8
    # The height map carries the physical heights: compare with h at the texel centres.
    U, V = texel_uv(SIZE, SIZE)
    h_true, _, _ = bumps(U, V)
    lo, hi = float(info_text(files["height"], "min")), float(info_text(files["height"], "max"))
    h_img, hinfo = read_png(files["height"])
    assert hinfo["bit_depth"] == 16
    assert np.abs(lo + h_img * (hi - lo) - h_true).max() < 2e-3 * (hi - lo) + 1e-4


def info_text(path, key):
    return read_png(path)[1]["text"][f"meshbake:height_{key}"]


def test_rotated_uvs_decode_through_glb(high_field, tmp_path):
    # Lengyel: the last check's figure is its own (test_mikktspace has the MikkTSpace round trip).
    result = meshbake.bake(high_field, swirled_grid(), size=SIZE, samples=4, maps=("normal",), tangents="lengyel")
    files = result.save(tmp_path, stem="rot")
    P, N, T, w, _, _, decoded = decode_baked(files["glb"], files["normal"], SIZE)
    truth = field_normal(bumps, P)
    err = angle_deg(decoded, truth)
    assert err.mean() < 0.3 and np.percentile(err, 99) < 0.8
    # The case discriminates: storing the transpose (the orthonormal shortcut) would fail it.
    B = w[:, None] * np.cross(N, T)
    naive = unit(np.stack([np.sum(v * truth, axis=1) for v in (T, B, N)], axis=1))
    naive_err = angle_deg(decode_tangent_space(naive, N, T, w), truth)
    assert np.percentile(naive_err, 99) > 0.8
    assert np.linalg.norm(T, axis=1).min() < 0.95


def test_mesh_baked_onto_itself_is_flat():
    import trimesh

    high = heightfield_mesh(40)
    uv = high.vertices[:, :2].copy()
    low = trimesh.Trimesh(high.vertices, high.faces, vertex_normals=high.vertex_normals, process=False,
                          visual=trimesh.visual.TextureVisuals(uv=uv))
    result = meshbake.bake(high, low, size=128, samples=4, maps=("normal", "height"), padding=2)
    ts = result.maps["normal"][result.valid]
    assert angle_deg(ts, np.array([0.0, 0.0, 1.0])).max() < 0.05
    assert np.abs(result.maps["height"][result.valid]).max() < 1e-5


@pytest.fixture(scope="module")
def sphere_bake(tmp_path_factory):
    import trimesh

    ico = trimesh.creation.icosphere(subdivisions=2)
    normals = unit(ico.vertices + 0.05 * np.sin(7 * ico.vertices))  # authored, not recomputable
    low = trimesh.Trimesh(ico.vertices, ico.faces, vertex_normals=normals, process=False)
    assert len(low.faces) == 320 and not hasattr(low.visual, "uv")
    out = tmp_path_factory.mktemp("sphere")
    result = meshbake.bake(smooth_sphere(6), low, size=512, samples=4, maps=("normal", "object_normal"))
    files = result.save(out, stem="sphere")
    return low, result, files


def test_sphere_unwrapped_object_space(sphere_bake):
    low, result, files = sphere_bake
    assert result.report["low"]["unwrapped"]
    glb = read_glb(files["glb"])
    rows, cols, P, N, T, w = glb_texel_frames(glb, 512, 512)
    n_ray = unit(N)
    # Where the ray along the (interpolated) ray normal meets the unit sphere.
    b = np.sum(P * n_ray, axis=1)
    s = -b + np.sqrt(b * b - (np.sum(P * P, axis=1) - 1.0))
    truth = unit(P + s[:, None] * n_ray)
    obj, _ = read_png(files["object_normal"])
    err = angle_deg(decode_rgb(obj[rows, cols]), truth)
    assert err.mean() < 0.25 and np.percentile(err, 99) < 0.5
    ts, _ = read_png(files["normal"])
    err = angle_deg(decode_tangent_space(decode_rgb(ts[rows, cols]), N, T, w), truth)
    assert err.mean() < 0.5 and np.percentile(err, 99) < 2.0


def test_sphere_authored_normals_reach_glb(sphere_bake):
    low, result, files = sphere_bake
    glb = read_glb(files["glb"])
    vmap = result.low.metadata["unwrap_vmapping"]
    # Every GLB vertex sits on an input vertex and carries that vertex's authored normal.
    pos = glb["POSITION"].astype(np.float64)
    nearest = np.argmin(((pos[:, None, :] - low.vertices[None, :, :]) ** 2).sum(-1), axis=1)
    assert np.abs(pos - low.vertices[nearest]).max() < 1e-6
    assert np.abs(glb["NORMAL"] - low.vertex_normals[nearest]).max() < 1e-6
    assert len(vmap) >= len(low.vertices)


def test_back_faces_are_skipped_unless_kept():
    import trimesh

    # A plate hovering just above the heightfield, facing down: rays from above meet its back
    # face first. Skipped by default (the bake sees the field); kept, it hides the field.
    field = heightfield_mesh(120)
    lid = flat_grid(2)
    lid = trimesh.Trimesh(lid.vertices + [0, 0, 0.045], lid.faces[:, ::-1], process=False)
    high = trimesh.util.concatenate([field, lid])
    high = trimesh.Trimesh(high.vertices, high.faces,
                           vertex_normals=np.concatenate([field.vertex_normals, np.tile([0, 0, -1.0], (4, 1))]),
                           process=False)
    kw = dict(size=64, samples=1, maps=("object_normal",), ray_distance=0.05)
    skipped = meshbake.bake(high, flat_grid(2), **kw)
    truth = true_field_normal(64, 64)
    assert angle_deg(skipped.maps["object_normal"], truth).mean() < 0.5
    kept = meshbake.bake(high, flat_grid(2), keep_backfaces=True, **kw)
    assert angle_deg(kept.maps["object_normal"], np.array([0, 0, -1.0])).mean() < 0.5


def spikes(x, y):
    """A gentle field with a few tall, narrow bumps (under 1 % of the area), exact derivatives."""
    h, hx, hy = bumps(x, y, amp=0.01)
    for cx, cy in ((0.3, 0.3), (0.7, 0.6), (0.45, 0.8)):
        g = 0.12 * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * 0.02 ** 2))
        h, hx, hy = h + g, hx - g * (x - cx) / 0.02 ** 2, hy - g * (y - cy) / 0.02 ** 2
    return h, hx, hy


def test_spikes_taller_than_the_auto_ray_distance():
    result = meshbake.bake(heightfield_mesh(400, field=spikes), flat_grid(2), size=128, samples=1,
                           maps=("object_normal",))
    assert result.report["hit_fraction"] >= 0.999
    U, V = texel_uv(128, 128)
    _, hx, hy = spikes(U, V)
    truth = unit(np.dstack([-hx, -hy, np.ones_like(U)]))
    err = angle_deg(result.maps["object_normal"], truth)
    assert np.percentile(err, 99.9) < 3.0  # the spike flanks are steep; coarse texels there
