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
    """(flat texel index, owning face, barycentrics) of each texel centre inside a UV triangle."""
    U, V = texel_uv(width, height)
    pts = np.column_stack([U.ravel(), V.ravel()])
    owner = np.full(len(pts), -1)
    bary = np.zeros((len(pts), 3))
    for f, tri in enumerate(uv[faces]):
        lo, hi = tri.min(0), tri.max(0)
        cand = np.flatnonzero((pts[:, 0] >= lo[0]) & (pts[:, 0] <= hi[0]) & (pts[:, 1] >= lo[1]) & (pts[:, 1] <= hi[1]))
        if len(cand) == 0:
            continue
        m = np.column_stack([tri[1] - tri[0], tri[2] - tri[0]])
        if abs(np.linalg.det(m)) < 1e-14:
            continue
        b12 = np.linalg.solve(m, (pts[cand] - tri[0]).T).T
        b = np.column_stack([1 - b12.sum(1), b12])
        inside = (b >= -1e-9).all(1)
        owner[cand[inside]] = f
        bary[cand[inside]] = b[inside]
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
