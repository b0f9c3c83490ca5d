"""Mirrored UVs and UV seams: the tangent-space map decodes to the object-space map."""

import numpy as np
import trimesh
from analytic import (
    angle_deg,
    bumps,
    decode_baked,
    decode_rgb,
    field_normal,
    flat_grid,
    grid_faces,
    heightfield_mesh,
    smooth_sphere,
)

import meshbake
from meshbake.io.gltf import read_glb
from meshbake.io.png import read_png

SIZE = 256


def decoded_vs_object(files, size):
    P, _, _, w, rows, cols, decoded = decode_baked(files["glb"], files["normal"], size)
    obj, _ = read_png(files["object_normal"])
    return P, w, decoded, decode_rgb(obj[rows, cols])


def two_halves(n, uv_left, uv_right):
    """The unit square as two grids split at x = 0.5 (the axis column duplicated)."""
    t = np.linspace(0.0, 0.5, n)
    ty = np.linspace(0.0, 1.0, n)
    X, Y = np.meshgrid(t, ty)
    left = np.column_stack([X.ravel(), Y.ravel(), np.zeros(n * n)])
    right = left + [0.5, 0.0, 0.0]
    V = np.concatenate([left, right])
    F = np.concatenate([grid_faces(n), grid_faces(n) + n * n])
    uv = np.concatenate([uv_left(left), uv_right(right)])
    return trimesh.Trimesh(V, F, vertex_normals=np.tile([0, 0, 1.0], (len(V), 1)), process=False,
                           visual=trimesh.visual.TextureVisuals(uv=uv))


def test_mirrored_island_decodes_like_object_space(tmp_path):
    # Right half mirrored in u (u falls as x rises) on its own island: w = -1 there.
    low = two_halves(6, lambda p: np.column_stack([0.9 * p[:, 0], p[:, 1]]),
                     lambda p: np.column_stack([0.55 + 0.9 * (1.0 - p[:, 0]), p[:, 1]]))
    result = meshbake.bake(heightfield_mesh(200), low, size=SIZE, samples=4, maps=("normal", "object_normal"))
    files = result.save(tmp_path, stem="mirror")
    P, w, decoded, obj = decoded_vs_object(files, SIZE)
    assert np.all(w[P[:, 0] > 0.5 + 1e-6] == -1) and np.all(w[P[:, 0] < 0.5 - 1e-6] == 1)
    err = angle_deg(decoded, obj)
    assert err.mean() < 0.3 and np.percentile(err, 99) < 1.0
    near_axis = np.abs(P[:, 0] - 0.5) < 0.05
    assert near_axis.sum() > 100 and np.percentile(err[near_axis], 99) < 1.0
    assert np.percentile(angle_deg(decoded, field_normal(bumps, P)), 99) < 1.0


def symmetric_bumps(x, y, amp=0.04):
    """A heightfield symmetric about x = 0.5, so mirrored halves may share texels."""
    k, m = 2 * np.pi, 3 * np.pi
    h = amp * np.cos(k * (x - 0.5)) * np.cos(m * y)
    return h, -amp * k * np.sin(k * (x - 0.5)) * np.cos(m * y), -amp * m * np.cos(k * (x - 0.5)) * np.sin(m * y)


def test_mirrored_halves_sharing_texels(tmp_path):
    # The classic mirrored layout: both halves use the same texels (u = 1 - 2|x - 0.5|),
    # the axis vertices are shared (same UV), so meshbake splits them by handedness.
    low = flat_grid(9)
    x, y = low.vertices[:, 0], low.vertices[:, 1]
    low = flat_grid(9, uv=np.column_stack([1.0 - 2.0 * np.abs(x - 0.5), y]))
    high = heightfield_mesh(200, field=symmetric_bumps)
    result = meshbake.bake(high, low, size=SIZE, samples=4, maps=("normal",))
    assert any("overlapping UVs" in w for w in result.report["warnings"])
    files = result.save(tmp_path, stem="shared")
    for keep in (lambda p: p[:, 0] < 0.5, lambda p: p[:, 0] > 0.5):
        P, _, _, _, _, _, decoded = decode_baked(files["glb"], files["normal"], SIZE, keep)
        err = angle_deg(decoded, field_normal(symmetric_bumps, P))
        assert err.mean() < 0.3 and np.percentile(err, 99) < 1.0


def test_uv_seams_decode_like_object_space(tmp_path):
    # A cylinder-like band cut by xatlas into charts: many seams on a curved surface.
    ico = trimesh.creation.icosphere(subdivisions=2)
    low = trimesh.Trimesh(ico.vertices, ico.faces, process=False)
    result = meshbake.bake(smooth_sphere(5), low, size=SIZE, samples=4, maps=("normal", "object_normal"))
    files = result.save(tmp_path, stem="seams")
    glb = read_glb(files["glb"])
    # Seam vertices: positions that appear more than once in the GLB.
    _, inverse, counts = np.unique(glb["POSITION"], axis=0, return_inverse=True, return_counts=True)
    assert (counts > 1).any()
    P, w, decoded, obj = decoded_vs_object(files, SIZE)
    err = angle_deg(decoded, obj)
    assert err.mean() < 0.3 and np.percentile(err, 99) < 1.0
    seam_points = glb["POSITION"][counts[inverse.ravel()] > 1]
    d = np.min(np.linalg.norm(P[:, None, :] - seam_points[None, ::4, :], axis=2), axis=1)
    near_seam = d < 0.05
    assert near_seam.sum() > 100 and np.percentile(err[near_seam], 99) < 1.0
