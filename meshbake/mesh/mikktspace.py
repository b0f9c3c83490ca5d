"""MikkTSpace tangents (Morten Mikkelsen's reference mikktspace.c, as Blender, Unity and Unreal run it).

Contract
- ``corner_tangents(positions, normals, uv) -> (3F, 4) float64``. Inputs are
  per corner: corner ``3f + k`` is corner k of triangle f; positions and
  normals (3F, 3), uv (3F, 2) in the OBJ convention (v up, which is what
  MikkTSpace is given by Blender; from a glTF file pass v = 1 - t). Out: per
  corner xyz = the unit tangent (along increasing u, orthogonal to that
  corner's normal) and w = +1 / -1, the bitangent sign: a viewer rebuilds
  B = w * cross(N, T). ``corner_groups`` returns the same plus, per corner,
  the tangent-space group it took its frame from (-1 for the defaults).
- Inputs are read as float32, as engines store them; every equality below is
  float32 equality (-0 == +0).
- The rules, in order (each as the reference does it):
  1. Weld: corners with identical position, normal and UV are one vertex.
  2. A triangle with two identical corner positions is degenerate; it takes
     no part in 3-7 (see 8).
  3. Per triangle, from positions and UVs: the signed UV area A (x2) and
     dP/du up to scale (eq. 18 of Mikkelsen's thesis); the triangle preserves
     orientation iff A > 0. Its tangent is that vector, unit, times sign(A).
     It is "good" when A, |dP/du|^2 and |dP/dv|^2 all exceed FLT_MIN; other
     triangles (degenerate UVs) "group with anything": they contribute no
     tangent and take the orientation of the first group that reaches them.
  4. Neighbours: two triangles are adjacent across an edge whose welded end
     vertices they run along in opposite directions (on a non-manifold edge
     the k-th edge one way pairs with the k-th the other way, in triangle
     order).
  5. Groups: the corners at one welded vertex are split into groups, each a
     fan connected across shared edges with one orientation. Groups are made
     in corner order; a group grows through group-with-anything triangles,
     which adopt its orientation if none of their corners has a group yet.
  6. A group's tangent: the sum over its good triangles of their tangent
     projected into the corner's normal plane (unit) times the corner angle
     (the angle between the two edges there, both projected into that plane;
     the acos is Blender's fast_acosf), normalised. Every corner of the group
     gets it, with w = +1 if the group preserves orientation, else -1.
  7. A corner no group reached gets the defaults T = (1, 0, 0), w = -1.
  8. A corner of a degenerate triangle copies the frame of the first corner
     (in corner order) of a non-degenerate triangle at the same welded vertex,
     else keeps the defaults.
  Blender's port (mikktspace.hh, whose output the tests compare with) drops
  the reference's angular sub-group split; at its default threshold of 180
  degrees that split only ever parts exactly opposite tangents, so it is left
  out here too.
- Vectorised: sorting, a connected-components pass and bincounts; only
  group-with-anything triangles touching groups are walked in Python (their
  outcome depends on the order groups reach them).
"""

from __future__ import annotations

import numpy as np

from .interp import dot, normalised

FLT_MIN = np.float32(np.finfo(np.float32).tiny)
DEFAULT_TANGENT = (1.0, 0.0, 0.0)
DEFAULT_SIGN = -1.0  # the reference's zero-initialised "orientation preserving" flag


def corner_tangents(positions, normals, uv) -> np.ndarray:
    """Per-corner MikkTSpace frames (3F, 4); see the module contract."""
    return corner_groups(positions, normals, uv)[0]


def corner_groups(positions, normals, uv):
    """(frames (3F, 4), group (3F,) int64): the frames and the group each corner took its frame from."""
    p, n, t = _float32_corners(positions, normals, uv)
    nc = len(p)
    frames = np.tile([*DEFAULT_TANGENT, DEFAULT_SIGN], (nc, 1))
    group = np.full(nc, -1, dtype=np.int64)
    degenerate = _degenerate(p)
    if degenerate.all():  # also no triangle at all
        return frames, group
    weld = first_equal(np.concatenate([p, n, t], axis=1).view(np.uint64))  # 8 floats as 4 words
    tri = _triangle_tangents(p, t)
    live = np.repeat(~degenerate, 3)  # corners of non-degenerate triangles
    good = live & np.repeat(tri["good"], 3)
    orient = np.repeat(tri["orient"], 3)
    nxt, prv = _fan_links(weld, live)
    group, orient = _groups(nxt, prv, good, live, orient)
    tangent = _group_tangents(p, n, tri["tangent"], group, good)
    assigned = group >= 0
    if assigned.any():
        g = np.where(assigned, group, 0)
        frames[:, :3] = np.where(assigned[:, None], tangent[g], frames[:, :3])
        frames[:, 3] = np.where(assigned, np.where(orient[g], 1.0, -1.0), DEFAULT_SIGN)
    _copy_to_degenerate(frames, group, weld, live)
    return frames, group


def _float32_corners(positions, normals, uv):
    p, n, t = (np.asarray(a, dtype=np.float32) for a in (positions, normals, uv))
    if p.ndim != 2 or p.shape[1] != 3 or len(p) % 3 or n.shape != p.shape or t.shape != (len(p), 2):
        raise ValueError(f"need per-corner (3F, 3) positions and normals and (3F, 2) uv, got "
                         f"{p.shape}, {n.shape}, {t.shape}")
    # + 0 turns -0.0 into +0.0, so bitwise keys agree with float equality.
    return p + np.float32(0), n + np.float32(0), t + np.float32(0)


def first_equal(rows: np.ndarray) -> np.ndarray:
    """For each row of an (N, K) integer array, the index of the first row equal to it."""
    rows = np.ascontiguousarray(rows)
    h = _hash_rows(rows)
    order = np.argsort(h)
    hs = h[order]
    start = np.flatnonzero(np.r_[True, hs[1:] != hs[:-1]])
    first = np.minimum.reduceat(order, start)
    rep = np.empty(len(rows), dtype=np.int64)
    rep[order] = np.repeat(first, np.diff(np.r_[start, len(rows)]))
    if not np.array_equal(rows[rep], rows):  # a hash collision (never seen): the exact, slower way
        keys = rows.view(np.dtype((np.void, rows.dtype.itemsize * rows.shape[1]))).ravel()
        _, index, inverse = np.unique(keys, return_index=True, return_inverse=True)
        rep = index[inverse.ravel()]
    return rep


def _hash_rows(rows: np.ndarray) -> np.ndarray:
    h = np.full(len(rows), 0x9E3779B97F4A7C15, dtype=np.uint64)
    with np.errstate(over="ignore"):
        for k in range(rows.shape[1]):
            h ^= rows[:, k].astype(np.uint64)
            h *= np.uint64(0xBF58476D1CE4E5B9)
            h ^= h >> np.uint64(31)
    return h


def _degenerate(p):
    """Triangles with two identical corner positions (rule 2)."""
    a, b, c = p[0::3], p[1::3], p[2::3]
    return (a == b).all(1) | (a == c).all(1) | (b == c).all(1)


def _triangle_tangents(p, t):
    """Rule 3, in float32 like the reference so that its zero tests decide alike."""
    d1, d2 = p[1::3] - p[0::3], p[2::3] - p[0::3]
    e1, e2 = t[1::3] - t[0::3], t[2::3] - t[0::3]
    area = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    v_s = e2[:, 1:2] * d1 - e1[:, 1:2] * d2
    v_t = e1[:, 0:1] * d2 - e2[:, 0:1] * d1
    len_s, len_t = np.sum(v_s * v_s, axis=1), np.sum(v_t * v_t, axis=1)
    orient = area > 0
    good = (np.abs(area) > FLT_MIN) & (len_s > FLT_MIN) & (len_t > FLT_MIN)
    tangent = normalised(v_s.astype(np.float64), fallback=(0.0, 0.0, 0.0), axis=-1)
    tangent *= np.where(orient, 1.0, -1.0)[:, None]
    return {"orient": orient, "good": good, "tangent": tangent}


def _fan_links(weld, live):
    """Rule 4 as links between the corners at one vertex: ``nxt[c]`` is the corner of the
    neighbour across the edge leaving c, ``prv[c]`` the one across the edge arriving at c (-1: none).

    Half-edge c runs from corner c to corner succ(c) of its triangle, so partner half-edges
    give the links directly: nxt[c] = succ(partner[c]) and prv[c] = partner[pred(c)].
    """
    nc = len(weld)
    corner = np.arange(nc).reshape(-1, 3)
    succ, pred = np.roll(corner, -1, axis=1).ravel(), np.roll(corner, 1, axis=1).ravel()
    half = np.flatnonzero(live)
    a, b = weld[half], weld[succ[half]]
    key = (np.minimum(a, b) * nc + np.maximum(a, b)) * 2 + (a > b)
    order = np.argsort(key, kind="stable")  # stable: triangle order within one edge and direction
    sk = key[order]
    start = np.flatnonzero(np.r_[True, sk[1:] != sk[:-1]])
    rank = np.arange(len(sk)) - np.repeat(start, np.diff(np.r_[start, len(sk)]))
    forward = np.flatnonzero(sk % 2 == 0)
    # The k-th edge one way pairs with the k-th the other way (the reference's greedy scan).
    q = np.searchsorted(sk, sk[forward] + 1) + rank[forward]
    ok = q < len(sk)
    ok[ok] = sk[q[ok]] == sk[forward[ok]] + 1
    partner = np.full(nc, -1, dtype=np.int64)
    h0, h1 = half[order[forward[ok]]], half[order[q[ok]]]
    partner[h0], partner[h1] = h1, h0
    nxt = np.where(partner >= 0, succ[np.maximum(partner, 0)], -1)
    return nxt, partner[pred]


def _groups(nxt, prv, good, live, orient):
    """Rule 5: per corner its group (-1: none) and per group its orientation."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    nc = len(nxt)
    c = np.flatnonzero(good & (nxt >= 0))
    c = c[good[nxt[c]] & (orient[nxt[c]] == orient[c])]
    graph = coo_matrix((np.ones(len(c), dtype=np.int8), (c, nxt[c])), shape=(nc, nc)).tocsr()
    _, label = connected_components(graph, directed=False)
    label = label.astype(np.int64)
    label[~good] = -1
    any_corner = live & ~good  # corners of group-with-anything triangles
    if any_corner.any():
        label = _grow_through_any(label, nxt, prv, good, any_corner, orient)
    # Group orientation: that of the corner that founded it (good corners all agree).
    n_groups = int(label.max()) + 1 if (label >= 0).any() else 0
    group_orient = np.zeros(n_groups, dtype=bool)
    founder = good & (label >= 0)
    group_orient[label[founder]] = orient[founder]
    return label, group_orient


def _grow_through_any(label, nxt, prv, good, any_corner, orient):
    """Rule 5's order-dependent part: groups, in the order of their first corner, grow through
    group-with-anything corners (which take the group's orientation when their triangle has no
    group yet) and absorb the fans of the same orientation they reach. Walks only those corners."""
    near = _any_neighbours(label, nxt, prv, good, any_corner)
    if not near:
        return label
    first = np.full(int(label.max()) + 1, len(label), dtype=np.int64)
    np.minimum.at(first, label[good], np.flatnonzero(good))
    group_orient = orient[np.minimum(first, len(label) - 1)].tolist()
    links = {g: (int(nxt[g]), int(prv[g])) for g in np.flatnonzero(any_corner).tolist()}
    root, owner, tri_orient = {}, {}, {}
    for k in sorted(near, key=lambda k: first[k]):
        if k in root:
            continue
        root[k] = k
        o = group_orient[k]
        stack = list(near[k])
        while stack:
            g = stack.pop()
            if g in owner or tri_orient.setdefault(g // 3, o) != o:
                continue
            owner[g] = k
            for nb in links[g]:
                if nb in links:
                    stack.append(nb)
                elif nb >= 0 and good[nb]:
                    k2 = int(label[nb])
                    if k2 not in root and group_orient[k2] == o:
                        root[k2] = k
                        stack.extend(near.get(k2, ()))
    return _relabel(label, owner, root)


def _any_neighbours(label, nxt, prv, good, any_corner):
    """{group: [group-with-anything corners linked to one of its corners]}."""
    g = np.repeat(np.flatnonzero(any_corner), 2)
    nb = np.column_stack([nxt[any_corner], prv[any_corner]]).ravel()
    keep = nb >= 0
    keep[keep] = good[nb[keep]]
    near = {}
    for k, corner in zip(label[nb[keep]].tolist(), g[keep].tolist()):
        near.setdefault(k, []).append(corner)
    return near


def _relabel(label, owner, root):
    """Labels after the walk: owned corners get their group, absorbed groups their root's label."""
    label = label.copy()
    if owner:
        label[np.fromiter(owner, dtype=np.int64)] = np.fromiter(owner.values(), dtype=np.int64)
    merged = {k: r for k, r in root.items() if k != r}
    if merged:
        remap = np.arange(int(label.max()) + 1)
        remap[np.fromiter(merged, dtype=np.int64)] = np.fromiter(merged.values(), dtype=np.int64)
        hit = label >= 0
        label[hit] = remap[label[hit]]
    return label


def fast_acos(x):
    """Blender's fast_acosf (cycles math_fast.h), the angle weight mikktspace.hh uses."""
    m = np.minimum(np.abs(x), 1.0)
    a = m * -0.02164095
    a += 0.077980478
    a *= m
    a += -0.213300989
    a *= m
    a += 1.5707963267
    a *= np.sqrt(1.0 - m)
    negative = x < 0
    a[negative] = np.pi - a[negative]
    return a


def _corner_angle(n, a, b):
    """Channel-major (3, N): the angle between edges a and b projected into the plane of unit n.

    Via dot products of the unprojected edges: (a - n(n.a)).(b - n(n.b)) = a.b - (n.a)(n.b),
    |a - n(n.a)|^2 = |a|^2 - (n.a)^2. A zero projected edge makes the cosine 0, as in the reference.
    """
    na, nb = dot(n, a), dot(n, b)
    length2 = np.maximum(dot(a, a) - na * na, 0.0) * np.maximum(dot(b, b) - nb * nb, 0.0)
    ok = length2 > 0
    cos = np.where(ok, (dot(a, b) - na * nb) / np.sqrt(np.where(ok, length2, 1.0)), 0.0)
    return fast_acos(np.clip(cos, -1.0, 1.0))


def _group_tangents(p, n, tri_tangent, group, good):
    """Rule 6: per-group unit tangent (zero when nothing contributed, as in the reference)."""
    n_groups = int(group.max()) + 1 if len(group) and group.max() >= 0 else 0
    # Channel-major (3, 3F): each channel one contiguous row; the next and previous corner of
    # every corner by rolling within its triangle (no gathers).
    pt = np.ascontiguousarray(p.T)
    nt = np.ascontiguousarray(n.T)
    tri = pt.reshape(3, -1, 3)
    weight = _corner_angle(nt, np.roll(tri, -1, axis=2).reshape(3, -1) - pt,
                           np.roll(tri, 1, axis=2).reshape(3, -1) - pt)
    weight[~good] = 0.0  # only good triangles contribute
    t = np.repeat(np.ascontiguousarray(tri_tangent.T, dtype=np.float32), 3, axis=1)
    t -= nt * dot(nt, t)  # into the corner's normal plane, then unit length times the angle
    length = np.sqrt(dot(t, t))
    t *= np.where(length > 0, weight / np.where(length > 0, length, 1.0), 0.0)
    index = np.where(good, group, 0)
    total = np.stack([np.bincount(index, weights=t[k], minlength=n_groups) for k in range(3)])
    return normalised(total, fallback=(0.0, 0.0, 0.0)).T


def _copy_to_degenerate(frames, group, weld, live):
    """Rule 8, in place."""
    dead = np.flatnonzero(~live)
    if len(dead) == 0:
        return
    source = np.full(len(weld), len(weld), dtype=np.int64)
    alive = np.flatnonzero(live)
    np.minimum.at(source, weld[alive], alive)
    src = source[weld[dead]]
    found = src < len(weld)
    frames[dead[found]] = frames[src[found]]
    group[dead[found]] = group[src[found]]
