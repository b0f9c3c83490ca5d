"""The hard-surface case of issue 20, built analytically: a rounded box high with floating details near edges and
corners, onto a hard-edged box low (split normals, one UV island per face). Shared by tests/test_hard_surface.py
and benchmarks/bench_hard_surface.py.

Ground truth comes from the construction, not from meshbake: each detail's footprint is its box's projection on
the face below, mapped through that face's (affine) UVs; coverage of a texel is the share of its n x n stratum
centres inside it.
"""

from __future__ import annotations

import numpy as np
import trimesh

HALF = 1.0  # the low box: [-1, 1]^3
RADIUS = 0.1  # the high's rounded edges
HIGH_HALF = HALF - 0.004  # the high's flat faces, just inside the low's
ISLAND = 0.3  # UV side of each face's island; islands on a 3 x 2 grid
# Floating boxes: (face axis, face sign, centre (a, b) in the face's in-plane axes, half size, gap, thickness).
# A gap + thickness of 0.12 = 6 % of the face (2 units): a detail rising that far above the face.
DETAILS = [
    (2, 1.0, (0.62, 0.0), 0.08, 0.07, 0.05),  # +Z, near the +X edge
    (2, 1.0, (-0.62, -0.62), 0.08, 0.07, 0.05),  # +Z, near the (-X, -Y) corner
    (0, 1.0, (0.0, 0.6), 0.08, 0.07, 0.05),  # +X, near its edge with +Z
]
FACES = [(0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0), (2, 1.0), (2, -1.0)]


def in_plane(axis):
    """The face's two in-plane axes (a, b), right-handed with the normal for sign +1."""
    return {0: (1, 2), 1: (2, 0), 2: (0, 1)}[axis]


def island_origin(index):
    col, row = index % 3, index // 3
    return np.array([col / 3 + (1 / 3 - ISLAND) / 2, row / 2 + (0.5 - ISLAND) / 2])


def face_uv(index, pa, pb):
    """UV of the points with in-plane coordinates (pa, pb) = (p[ia], p[ib]) on face ``index``
    (u runs along sign * p[ia], so no island is mirrored)."""
    axis, sign = FACES[index]
    a = sign * np.asarray(pa, dtype=np.float64) / HALF
    b = np.asarray(pb, dtype=np.float64) / HALF
    return island_origin(index) + ISLAND * np.stack([(a + 1) / 2, (b + 1) / 2], axis=-1)


def low_box():
    """12 triangles, 24 vertices: 4 per face with the face's normal (hard edges), one UV island per face."""
    vertices, normals, uvs, faces = [], [], [], []
    for index, (axis, sign) in enumerate(FACES):
        ia, ib = in_plane(axis)
        corners = [(-1, -1), (1, -1), (1, 1), (-1, 1)]
        base = len(vertices)
        for a, b in corners:
            p = np.zeros(3)
            p[axis], p[ia], p[ib] = sign * HALF, a * sign, b  # a mirrored on the - side keeps faces outward
            n = np.zeros(3)
            n[axis] = sign
            vertices.append(p)
            normals.append(n)
            uvs.append(face_uv(index, p[ia], p[ib]))
        faces += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    mesh = trimesh.Trimesh(np.array(vertices), np.array(faces), vertex_normals=np.array(normals), process=False,
                           visual=trimesh.visual.TextureVisuals(uv=np.array(uvs)))
    return mesh


def rounded_box(n=40):
    """The cube's surface, subdivided n x n per face, pushed onto a box of rounded edges (radius RADIUS)."""
    grid = trimesh.creation.box(extents=(2, 2, 2))
    while len(grid.faces) < 12 * n * n:
        grid = grid.subdivide()
    p = np.asarray(grid.vertices, dtype=np.float64) * HIGH_HALF
    inner = np.clip(p, -(HIGH_HALF - RADIUS), HIGH_HALF - RADIUS)
    out = p - inner
    length = np.linalg.norm(out, axis=1, keepdims=True)
    v = inner + RADIUS * out / np.maximum(length, 1e-12)
    return trimesh.Trimesh(v, grid.faces, process=True)


def detail_box(axis, sign, centre, half, gap, thickness):
    ia, ib = in_plane(axis)
    extents, middle = np.zeros(3), np.zeros(3)
    extents[[ia, ib, axis]] = 2 * half, 2 * half, thickness
    middle[ia], middle[ib] = centre
    middle[axis] = sign * (HALF + gap + thickness / 2)
    box = trimesh.creation.box(extents=extents)
    box.apply_translation(middle)
    return box


def high_mesh():
    parts = [rounded_box()] + [detail_box(*d) for d in DETAILS]
    return trimesh.util.concatenate(parts)


def footprint_uv(detail):
    """The detail's footprint on its face: [u0, u1] x [v0, v1]."""
    axis, sign, (ca, cb), half = detail[:4]
    index = FACES.index((axis, sign))
    # The face's UV is affine in (p[ia], p[ib]): the corners of the projected box.
    a = np.array([ca - half, ca + half])
    b = np.array([cb - half, cb + half])
    corners = face_uv(index, a[[0, 1, 0, 1]], b[[0, 0, 1, 1]])
    return corners.min(axis=0), corners.max(axis=0)


def coverage(lo, hi, size, samples=4):
    """(H, W) share of each texel's stratum centres inside the UV rectangle [lo, hi] (row 0 = top)."""
    w = h = size
    n = int(round(np.sqrt(samples)))
    offs = (np.arange(n) + 0.5) / n
    u = ((np.arange(w)[:, None] + offs[None, :]) / w).ravel()
    v = 1.0 - ((np.arange(h)[:, None] + offs[None, :]) / h).ravel()
    cu = ((u >= lo[0]) & (u <= hi[0])).reshape(w, n).mean(axis=1)
    cv = ((v >= lo[1]) & (v <= hi[1])).reshape(h, n).mean(axis=1)
    return cv[:, None] * cu[None, :]


def face_texels(index, size, inset_texels=0.0):
    """(H, W) mask of texels whose centre lies on face ``index``'s island, at least ``inset_texels`` inside."""
    lo = island_origin(index) + inset_texels / size
    hi = island_origin(index) + ISLAND - inset_texels / size
    c = (np.arange(size) + 0.5) / size
    u, v = c[None, :], 1.0 - c[:, None]
    return (u > lo[0]) & (u < hi[0]) & (v > lo[1]) & (v < hi[1])


def edges():
    """Every hard edge as (face i, face j, (ti -> (a, b) on face i), same on face j), sampled at t in (0, 1)."""
    out = []
    for i, (ax_i, s_i) in enumerate(FACES):
        for j, (ax_j, s_j) in enumerate(FACES):
            if j <= i or ax_i == ax_j:
                continue
            out.append((i, j))
    return out


def edge_points(i, j, t):
    """3D points along the edge shared by faces i and j, at parameters t in (0, 1)."""
    (ax_i, s_i), (ax_j, s_j) = FACES[i], FACES[j]
    free = 3 - ax_i - ax_j
    p = np.zeros((len(t), 3))
    p[:, ax_i], p[:, ax_j] = s_i * HALF, s_j * HALF
    p[:, free] = (2 * np.asarray(t) - 1) * HALF
    return p


def point_uv(index, p):
    """UV on face ``index`` of 3D points on it."""
    axis, sign = FACES[index]
    ia, ib = in_plane(axis)
    return face_uv(index, p[:, ia], p[:, ib])
