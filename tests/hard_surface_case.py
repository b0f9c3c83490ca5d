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


def _edge_normal(normal, f, p, size):
    """The object normal on face f's side of edge points p: the first two texels in, extrapolated to the edge."""
    uv = point_uv(f, p)
    inward = np.sign(island_origin(f) + ISLAND / 2 - uv) * (np.abs(island_origin(f) + ISLAND / 2 - uv) > 0.1)
    values, dist = [], []
    for k in (0.5, 1.5):
        q = uv + inward * k / size
        col = np.clip((q[:, 0] * size).astype(int), 0, size - 1)
        row = np.clip(((1 - q[:, 1]) * size).astype(int), 0, size - 1)
        centre = np.stack([(col + 0.5) / size, 1 - (row + 0.5) / size], axis=1)
        dist.append(np.abs(np.sum((centre - uv) * inward, axis=1)) * size)  # texels from the edge
        values.append(normal[row, col])
    slope = (values[0] - values[1]) / np.maximum(dist[1] - dist[0], 1e-6)[:, None]
    n = values[0] + slope * dist[0][:, None]
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def measure(result, size, samples=4):
    """The issue's figures of a bake of this case (object_normal and height maps):
    per detail (centre offset in texels, IoU), edge p90 degrees, misses, flat interior p99 degrees."""
    height, normal = result.maps["height"], result.maps["object_normal"]
    out = {"details": [], "misses": int(result.report["misses"])}
    for d in DETAILS:
        lo, hi = footprint_uv(d)
        truth = coverage(lo, hi, size, samples)
        index = FACES.index(d[:2])
        top = d[4] + d[5] + (HALF - HIGH_HALF)  # the detail's top above the high's flat face
        c = (np.arange(size) + 0.5) / size
        near = ((c[None, :] > lo[0] - 0.03) & (c[None, :] < hi[0] + 0.03)
                & (1 - c[:, None] > lo[1] - 0.03) & (1 - c[:, None] < hi[1] + 0.03))  # this detail only
        got = np.where(near, np.clip((height + (HALF - HIGH_HALF)) / top, 0.0, 1.0), 0.0)
        rows, cols = np.mgrid[0:size, 0:size]

        def centre(w):
            return np.array([(w * cols).sum(), (w * rows).sum()]) / max(w.sum(), 1e-12)

        iou = np.minimum(got, truth).sum() / max(np.maximum(got, truth).sum(), 1e-12)
        out["details"].append({"offset_texels": float(np.linalg.norm(centre(got) - centre(truth))),
                               "iou": float(iou)})
    angles = []
    t = np.linspace(0.02, 0.98, 200)
    for i, j in edges():
        p = edge_points(i, j, t)
        sides = [_edge_normal(normal, f, p, size) for f in (i, j)]
        cos = np.clip(np.sum(sides[0] * sides[1], axis=1), -1, 1)
        angles.append(np.degrees(np.arccos(cos)))
    out["edge_p90_deg"] = float(np.percentile(np.concatenate(angles), 90))
    flat = []
    band = RADIUS + 0.1  # the rounded edge and the skew band
    for index, (axis, sign) in enumerate(FACES):
        ia, ib = in_plane(axis)
        c = (np.arange(size) + 0.5) / size
        u, v = np.meshgrid(c, 1.0 - c)
        o = island_origin(index)
        a = ((u - o[0]) / ISLAND * 2 - 1) * sign * HALF
        b = ((v - o[1]) / ISLAND * 2 - 1) * HALF
        keep = (np.abs(a) < HALF - band) & (np.abs(b) < HALF - band)
        for d in DETAILS:
            if d[:2] == (axis, sign):
                keep &= ~((np.abs(a - d[2][0]) < d[3] + 0.05) & (np.abs(b - d[2][1]) < d[3] + 0.05))
        want = np.zeros(3)
        want[axis] = sign
        cos = np.clip(normal[keep] @ want, -1, 1)
        flat.append(np.degrees(np.arccos(cos)))
    out["flat_p99_deg"] = float(np.percentile(np.concatenate(flat), 99))
    return out
