"""Tangent frames against analytic parametrisations and against authored glTF tangents."""

from pathlib import Path

import numpy as np
import pytest
import trimesh
from analytic import flat_grid, unit

import meshbake
from meshbake.io.gltf import read_glb
from meshbake.mesh.tangent_space import split_handedness

DATA = Path(__file__).parent / "data"


def test_plane_tangent_follows_u_and_bitangent_v():
    # uv = (x, y): T = +x, and B = w cross(N, T) must be +y (toward the image's top).
    t = meshbake.tangents(flat_grid(5))
    assert np.allclose(t[:, :3], [1, 0, 0]) and np.all(t[:, 3] == 1)


def test_rotated_and_scaled_uvs():
    # uv = R(30 deg) * 3 * (x, y): dP/du is the rotated x axis whatever the scale.
    a = np.radians(30)
    base = flat_grid(4)
    xy = base.vertices[:, :2]
    uv = 3 * xy @ np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])
    t = meshbake.tangents(flat_grid(4, uv=uv))
    expected = np.array([np.cos(a), -np.sin(a), 0.0])
    assert np.allclose(t[:, :3], expected, atol=1e-9) and np.all(t[:, 3] == 1)


def test_mirrored_uvs_have_negative_handedness():
    xy = flat_grid(4).vertices[:, :2]
    t = meshbake.tangents(flat_grid(4, uv=np.column_stack([1 - xy[:, 0], xy[:, 1]])))
    assert np.allclose(t[:, :3], [-1, 0, 0]) and np.all(t[:, 3] == -1)
    # B = w cross(N, T) = -cross(z, -x) = +y: still toward increasing v.
    b = t[:, 3:4] * np.cross([0, 0, 1.0], t[:, :3])
    assert np.allclose(b, [0, 1, 0])


@pytest.mark.parametrize("method, exact", [("lengyel", 1e-9), ("mikktspace", 1e-6)])  # MikkTSpace: float32
def test_sphere_tangents_match_longitude_derivative(method, exact):
    # A UV sphere with u = longitude / 2 pi: the tangent is d/d(longitude), exactly known.
    s = trimesh.creation.uv_sphere(radius=1.0, count=[32, 64])
    v = s.vertices
    lon = np.arctan2(v[:, 1], v[:, 0])
    u = (lon / (2 * np.pi)) % 1.0
    lat = np.arcsin(np.clip(v[:, 2], -1, 1))
    faces = s.faces
    # Cut the seam so that no triangle wraps around u = 0 / 1.
    uv = np.column_stack([u, lat / np.pi + 0.5])
    keep = np.ptp(uv[faces, 0], axis=1) < 0.5
    mesh = trimesh.Trimesh(v, faces[keep], vertex_normals=unit(v), process=False,
                           visual=trimesh.visual.TextureVisuals(uv=uv))
    t = meshbake.tangents(mesh, method)
    interior = (np.abs(v[:, 2]) < 0.9) & (u > 0.05) & (u < 0.95)
    expected = unit(np.column_stack([-v[interior, 1], v[interior, 0], np.zeros(interior.sum())]))
    cosang = np.sum(t[interior, :3] * expected, axis=1)
    assert cosang.min() > np.cos(np.radians(1.0))
    assert np.all(t[interior, 3] == 1)
    assert np.allclose(np.sum(t[:, :3] * unit(v), axis=1), 0, atol=exact)  # orthogonal to N


def test_degenerate_uvs_give_a_frame_not_nan():
    mesh = flat_grid(3, uv=np.zeros((9, 2)))
    t = meshbake.tangents(mesh)
    assert np.isfinite(t).all()
    assert np.allclose(np.linalg.norm(t[:, :3], axis=1), 1)
    assert np.allclose(t[:, :3] @ [0, 0, 1.0], 0)
    assert set(np.unique(t[:, 3])) <= {-1.0, 1.0}


def test_split_handedness_at_a_mirror_axis():
    # Left half u = x, right half u = 1 - x + ... mirrored about x = 0.5 with a shared axis column.
    mesh = flat_grid(5)
    x, y = mesh.vertices[:, 0], mesh.vertices[:, 1]
    uv = np.column_stack([np.where(x <= 0.5, x, 1.0 - x), y])
    mesh = flat_grid(5, uv=uv)
    split, vmap = split_handedness(mesh)
    assert len(split.vertices) == len(mesh.vertices) + 5  # the 5 axis vertices are duplicated
    assert np.array_equal(split.vertices, mesh.vertices[vmap])
    assert np.array_equal(split.visual.uv, mesh.visual.uv[vmap])
    t = meshbake.tangents(split)
    face_w = t[split.faces, 3]
    assert np.all(face_w == face_w[:, :1])  # every face sees one handedness
    right = split.vertices[split.faces].mean(axis=1)[:, 0] > 0.5
    assert np.all(face_w[right] == -1) and np.all(face_w[~right] == 1)


def test_agrees_with_authored_tangents_of_khronos_mirror_test():
    # NormalTangentMirrorTest ships tangents (w = +1 and -1) made by its authoring tool.
    g = read_glb(DATA / "NormalTangentMirrorTest.glb")
    uv = g["TEXCOORD_0"].astype(np.float64).copy()
    uv[:, 1] = 1.0 - uv[:, 1]
    mesh = trimesh.Trimesh(g["POSITION"], g["indices"], vertex_normals=g["NORMAL"], process=False,
                           visual=trimesh.visual.TextureVisuals(uv=uv))
    ours = meshbake.tangents(mesh)
    ref = g["TANGENT"].astype(np.float64)
    assert (ref[:, 3] < 0).any() and (ref[:, 3] > 0).any()
    assert np.array_equal(np.sign(ours[:, 3]), np.sign(ref[:, 3]))
    angle = np.degrees(np.arccos(np.clip(np.sum(ours[:, :3] * unit(ref[:, :3]), axis=1), -1, 1)))
    # Lengyel and the authoring tool weight faces differently; directions agree closely.
    assert np.median(angle) < 0.5 and np.percentile(angle, 90) < 5


def test_khronos_normal_tangent_test_decodes_as_domes(tmp_path):
    # NormalTangentTest's flat panels carry an authored map of round bumps, with their UVs
    # rotated and mirrored differently per panel and no TANGENT: viewers must generate
    # tangents. Decoded through ours, every bump must tilt outward from its own centre in
    # world space; a flipped bitangent would tilt half of them inward.
    from scipy import ndimage

    from meshbake.io.png import read_png
    from meshbake.mesh.raster import rasterise

    g = read_glb(DATA / "NormalTangentTest.glb")
    uv = g["TEXCOORD_0"].astype(np.float64).copy()
    uv[:, 1] = 1.0 - uv[:, 1]
    mesh = trimesh.Trimesh(g["POSITION"], g["indices"], vertex_normals=g["NORMAL"], process=False,
                           visual=trimesh.visual.TextureVisuals(uv=uv))
    mesh, _ = split_handedness(mesh)
    t = meshbake.tangents(mesh)
    png = tmp_path / "authored_normal.png"
    png.write_bytes(g["normal_texture_png"])
    img = read_png(png)[0][::4, ::4]  # 512^2 is plenty for the bumps
    f = mesh.faces
    flat = np.all(np.abs(mesh.vertex_normals[f][:, :, 2]) > 0.999, axis=1)  # not the real domes
    rec = rasterise(mesh.visual.uv, f, 512, 512, 1)
    keep = flat[rec.face]
    face, bary = rec.face[keep], rec.bary[keep].astype(np.float64)

    def at(a):
        return np.einsum("nk,nkc->nc", bary, a[f[face]])

    P, N, T = at(mesh.vertices), at(mesh.vertex_normals), at(t[:, :3])
    w = t[f[face, 0], 3]
    ts = img.reshape(-1, 3)[rec.texel[keep]] * 2 - 1
    n = unit(ts[:, :1] * T + ts[:, 1:2] * (w[:, None] * np.cross(N, T)) + ts[:, 2:] * N)
    tilted = np.linalg.norm(n[:, :2], axis=1) > 0.3
    xy, nxy = P[tilted, :2], n[tilted, :2]
    cells = np.floor((xy - xy.min(0)) / 0.01).astype(int) + 3  # a margin for the closing
    grid = np.zeros(cells.max(0) + 4, bool)
    grid[cells[:, 0], cells[:, 1]] = True
    labels, count = ndimage.label(ndimage.binary_closing(grid, iterations=2))
    assert count >= 12  # one cluster per normal-mapped bump
    label = labels[cells[:, 0], cells[:, 1]]
    outward = np.zeros(len(xy))
    for k in range(1, count + 1):
        m = label == k
        d = xy[m] - xy[m].mean(axis=0)
        outward[m] = np.sum(unit(d) * unit(nxy[m]), axis=1)
    assert outward.mean() > 0.95 and (outward > 0).mean() > 0.97
