"""Analytic test surfaces whose normals are known in closed form, and decode helpers.

Nothing here calls the code under test to produce a ground truth: heightfields
carry their exact derivatives, spheres their exact normals.
"""

from __future__ import annotations

import numpy as np
import trimesh

AMP = 0.04


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def bumpy_sphere(subdivisions=5, amp=0.03):
    """A unit icosphere whose radius is 1 + amp * sin(4x) sin(4y + 1) sin(4z + 2), with its smooth vertex normals."""
    s = trimesh.creation.icosphere(subdivisions=subdivisions)
    d = unit(np.asarray(s.vertices))
    r = 1 + amp * np.sin(4 * d[:, 0]) * np.sin(4 * d[:, 1] + 1) * np.sin(4 * d[:, 2] + 2)
    m = trimesh.Trimesh(d * r[:, None], s.faces, process=False)
    return trimesh.Trimesh(m.vertices, m.faces, vertex_normals=m.vertex_normals, process=False)


def bumps(x, y, amp=AMP):
    """h, h_x, h_y of a smooth heightfield over the unit square."""
    kx, ky = 2 * np.pi * 1.0, 2 * np.pi * 1.5
    h = amp * np.sin(kx * x) * np.cos(ky * y)
    hx = amp * kx * np.cos(kx * x) * np.cos(ky * y)
    hy = -amp * ky * np.sin(kx * x) * np.sin(ky * y)
    return h, hx, hy


def heightfield_mesh(n=256, field=bumps):
    """A fine grid z = h(x, y) over [0, 1]^2 with its exact vertex normals."""
    t = np.linspace(0.0, 1.0, n)
    X, Y = np.meshgrid(t, t)
    h, hx, hy = field(X, Y)
    V = np.column_stack([X.ravel(), Y.ravel(), h.ravel()])
    N = unit(np.column_stack([-hx.ravel(), -hy.ravel(), np.ones(n * n)]))
    return trimesh.Trimesh(V, grid_faces(n), vertex_normals=N, process=False)


def grid_faces(n):
    i = np.arange(n * n).reshape(n, n)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, 1:].ravel(), i[1:, :-1].ravel()
    return np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])


def flat_grid(n=2, uv=None, normals=None):
    """The unit square at z = 0 as an n x n vertex grid, UVs = (x, y) unless given."""
    t = np.linspace(0.0, 1.0, n)
    X, Y = np.meshgrid(t, t)
    V = np.column_stack([X.ravel(), Y.ravel(), np.zeros(n * n)])
    uv = V[:, :2].copy() if uv is None else uv
    N = np.tile([0.0, 0.0, 1.0], (n * n, 1)) if normals is None else normals
    return trimesh.Trimesh(V, grid_faces(n), vertex_normals=N, process=False,
                           visual=trimesh.visual.TextureVisuals(uv=uv))


def texel_uv(width, height):
    """(u, v) of every texel centre, shaped (H, W)."""
    u = (np.arange(width) + 0.5) / width
    v = 1.0 - (np.arange(height) + 0.5) / height
    return np.meshgrid(u, v)


def angle_deg(a, b):
    return np.degrees(np.arccos(np.clip(np.sum(unit(a) * unit(b), axis=-1), -1.0, 1.0)))


def quantise(rgb, bits=8):
    q = 2 ** bits - 1
    return np.round(np.clip(rgb, 0, 1) * q) / q


def decode_rgb(rgb, convention="opengl"):
    v = np.asarray(rgb, dtype=np.float64)[..., :3] * 2 - 1
    if convention == "directx":
        v[..., 1] *= -1
    return unit(v)


def swirled_grid(n=4, twist=2.0):
    """Flat grid whose UVs are rotated about the centre by twist * r^2: every vertex by a
    different angle (no UV fold at these settings), so the interpolated T is far from unit."""
    t = np.linspace(0, 1, n)
    X, Y = np.meshgrid(t, t)
    xy = np.column_stack([X.ravel() - 0.5, Y.ravel() - 0.5])
    angle = twist * np.sum(xy ** 2, axis=1)
    c, s = np.cos(angle), np.sin(angle)
    uv = 0.5 + 0.68 * np.column_stack([c * xy[:, 0] - s * xy[:, 1], s * xy[:, 0] + c * xy[:, 1]])
    return flat_grid(n, uv=uv)


def smooth_sphere(subdivisions=6, radius=1.0):
    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return trimesh.Trimesh(s.vertices, s.faces, vertex_normals=unit(s.vertices), process=False)


# --- decoding a baked tangent-space map through a GLB, independently of meshbake ---

def glb_texel_frames(glb, width, height):
    """For each texel centre covered by the GLB's UV triangles (a brute-force point-in-triangle
    search written here, not meshbake's rasteriser): texel rows/cols, position, N, T, w."""
    uv = glb["TEXCOORD_0"].astype(np.float64).copy()
    uv[:, 1] = 1.0 - uv[:, 1]  # glTF t runs down; back to v up
    faces = glb["indices"]
    idx, owner, b = texel_owners(uv, faces, width, height)
    fv = faces[owner]

    def interp(a):
        return np.einsum("nk,nkc->nc", b, a.astype(np.float64)[fv])

    w = glb["TANGENT"][fv[:, 0], 3].astype(np.float64)
    return (idx // width, idx % width, interp(glb["POSITION"]), interp(glb["NORMAL"]),
            interp(glb["TANGENT"][:, :3]), w)


def texel_owners(uv, faces, width, height):
    """(flat texel index, owning face, barycentrics) of each texel centre inside a UV triangle (the
    later face where they overlap; faces with no UV area own nothing)."""
    U, V = texel_uv(width, height)
    pts = np.column_stack([U.ravel(), V.ravel()])
    tri = np.asarray(uv, dtype=np.float64)[np.asarray(faces)]
    lo, hi = tri.min(1), tri.max(1)
    # The texel centres in each triangle's bounding box (a texel wider, then the exact test).
    c0 = np.clip(np.floor(lo[:, 0] * width - 0.5).astype(int) - 1, 0, width - 1)
    c1 = np.clip(np.ceil(hi[:, 0] * width - 0.5).astype(int) + 1, 0, width - 1)
    r0 = np.clip(np.floor((1 - hi[:, 1]) * height - 0.5).astype(int) - 1, 0, height - 1)
    r1 = np.clip(np.ceil((1 - lo[:, 1]) * height - 0.5).astype(int) + 1, 0, height - 1)
    ncol, count = c1 - c0 + 1, (c1 - c0 + 1) * (r1 - r0 + 1)
    face = np.repeat(np.arange(len(tri)), count)
    k = np.arange(len(face)) - np.repeat(np.cumsum(count) - count, count)
    cand = (r0[face] + k // ncol[face]) * width + c0[face] + k % ncol[face]
    p = pts[cand]
    m = np.stack([tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]], axis=2)  # columns: the two edges
    det = m[:, 0, 0] * m[:, 1, 1] - m[:, 0, 1] * m[:, 1, 0]
    keep = ((p >= lo[face]) & (p <= hi[face])).all(1) & (np.abs(det[face]) >= 1e-14)
    face, cand, p = face[keep], cand[keep], p[keep]
    d, mf, df = p - tri[face, 0], m[face], det[face]
    b1 = (mf[:, 1, 1] * d[:, 0] - mf[:, 0, 1] * d[:, 1]) / df
    b2 = (mf[:, 0, 0] * d[:, 1] - mf[:, 1, 0] * d[:, 0]) / df
    b = np.column_stack([1 - b1 - b2, b1, b2])
    inside = (b >= -1e-9).all(1)
    face, cand, b = face[inside], cand[inside], b[inside]
    owner = np.full(len(pts), -1)
    np.maximum.at(owner, cand, face)
    mine = owner[cand] == face
    bary = np.zeros((len(pts), 3))
    bary[cand[mine]] = b[mine]
    idx = np.flatnonzero(owner >= 0)
    return idx, owner[idx], bary[idx]


def decode_tangent_space(ts, N, T, w):
    """normalize(x T + y B + z N), B = w cross(N, T): the glTF viewer's per-pixel decode."""
    B = w[:, None] * np.cross(N, T)
    return unit(ts[:, 0:1] * T + ts[:, 1:2] * B + ts[:, 2:3] * N)


def decode_baked(glb_path, normal_png, size, keep=None):
    """Decode a baked tangent-space PNG through its GLB's own tangents, texel by texel.

    Returns (P, N, T, w, rows, cols, decoded) for the texel centres the GLB's UV triangles
    cover (only faces whose centroid passes ``keep``, when given).
    """
    from meshbake.io.gltf import read_glb
    from meshbake.io.png import read_png

    glb = read_glb(glb_path)
    if keep is not None:
        faces = glb["indices"]
        glb = dict(glb, indices=faces[keep(glb["POSITION"][faces].mean(axis=1))])
    rows, cols, P, N, T, w = glb_texel_frames(glb, size, size)
    ts, _ = read_png(normal_png)
    return P, N, T, w, rows, cols, decode_tangent_space(decode_rgb(ts[rows, cols]), N, T, w)


def field_normal(field, P):
    """The exact normal of heightfield ``field`` above points P (uses x, y only)."""
    _, hx, hy = field(P[:, 0], P[:, 1])
    return unit(np.column_stack([-hx, -hy, np.ones(len(P))]))
