"""Rasteriser and padding on cases with known answers."""

import numpy as np

from meshbake.baking.pad import pad
from meshbake.mesh.raster import UVRasteriser, rasterise


def test_full_square_covers_each_sample_exactly_once():
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    for samples in (1, 4, 9, 16):
        rec = rasterise(uv, faces, 37, 23, samples)
        assert len(rec) == 37 * 23 * samples
        assert np.all(np.bincount(rec.texel, minlength=37 * 23) == samples)
        assert rec.stats["overlapping_samples"] == 0


def test_sample_positions_follow_the_texel_convention():
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    w, h, n = 16, 8, 2
    rec = rasterise(uv, faces, w, h, n * n)
    p = np.einsum("nk,nkc->nc", rec.bary.astype(float), uv[faces[rec.face]])
    r, c = rec.texel // w, rec.texel % w
    # Every sample sits at a stratum centre of its own texel: u = (c + (a + .5)/n)/W, v = 1 - (r + (b + .5)/n)/H.
    a = p[:, 0] * w - c
    b = (1 - p[:, 1]) * h - r
    assert np.allclose(np.sort(np.unique(np.round(a, 6))), [0.25, 0.75])
    assert np.allclose(np.sort(np.unique(np.round(b, 6))), [0.25, 0.75])


def brute_force_owners(uv, faces, w, h, n):
    """Per sample (row-major at n times the resolution): the last face containing it, or -1 (the contract)."""
    x = (np.arange(w * n) + 0.5) / (w * n)
    y = 1 - (np.arange(h * n) + 0.5) / (h * n)
    X, Y = np.meshgrid(x, y)
    p = np.column_stack([X.ravel(), Y.ravel()])
    owner = np.full(len(p), -1)
    for f, tri in enumerate(uv[faces]):
        e, q = np.roll(tri, -1, 0) - tri, p[:, None, :] - tri  # edges, and the sample from each corner
        d = e[:, 0] * q[..., 1] - e[:, 1] * q[..., 0]
        inside = np.all(d >= 0, axis=1) | np.all(d <= 0, axis=1)
        owner[inside] = f
    return owner, p


def test_overlapping_triangles_match_a_brute_force_and_bands_agree():
    rng = np.random.default_rng(5)
    uv = rng.random((30, 2))
    faces = np.array([[i, i + 1, i + 2] for i in range(0, 27, 3)])
    w, h, n = 200, 150, 2
    owner, p = brute_force_owners(uv, faces, w, h, n)
    r = UVRasteriser(uv, faces, w, h, n * n)
    whole = r.band(0, h)
    parts = [r.band(a, min(h, a + 7)) for a in range(0, h, 7)]
    assert sum(len(q) for q in parts) == len(whole)
    assert np.array_equal(np.sort(np.concatenate([q.texel for q in parts])), np.sort(whole.texel))
    # The sample's index at n times the resolution, from its texel and stratum b * n + a.
    row, col = whole.texel // w, whole.texel % w
    sb, sa = whole.stratum // n, whole.stratum % n
    index = (row * n + sb) * (w * n) + col * n + sa
    assert len(np.unique(index)) == len(whole)
    assert np.array_equal(np.sort(index), np.flatnonzero(owner >= 0))
    assert np.array_equal(whole.face, owner[index])
    # Barycentrics put each sample where it is.
    at = np.einsum("nk,nkc->nc", whole.bary.astype(float), uv[faces[whole.face]])
    assert np.abs(at - p[index]).max() < 1e-5
    assert whole.stats["overlapping_samples"] > 0  # the case has overlaps to resolve


def test_shared_edge_has_no_gap_and_no_double_cover():
    # A fan of thin triangles around the centre: every sample owned exactly once.
    k = 13
    ang = np.linspace(0, 2 * np.pi, k, endpoint=False)
    uv = np.vstack([[0.5, 0.5], np.column_stack([0.5 + 0.45 * np.cos(ang), 0.5 + 0.45 * np.sin(ang)])])
    faces = np.array([[0, 1 + i, 1 + (i + 1) % k] for i in range(k)])
    rec = rasterise(uv, faces, 128, 128, 1)
    assert rec.stats["overlapping_samples"] == 0
    assert len(np.unique(rec.texel)) == len(rec)
    c = (np.arange(128) + 0.5) / 128
    U, V = np.meshgrid(c, 1 - c)
    # Inside the inscribed circle of the polygon every texel is covered.
    inner = (U - 0.5) ** 2 + (V - 0.5) ** 2 < (0.45 * np.cos(np.pi / k) - 0.01) ** 2
    covered = np.zeros(128 * 128, bool)
    covered[rec.texel] = True
    assert covered.reshape(128, 128)[inner].all()


def test_samples_exactly_on_a_shared_diagonal_belong_to_one_triangle():
    """Grids of quads split along either diagonal, at sizes where texel centres fall exactly on the
    diagonals: every sample of the unit square is owned exactly once (the two triangles of an edge walk it in
    opposite directions and must agree on its crossing to the bit)."""
    for cells, size, samples, anti in ((3, 32, 1, True), (4, 32, 1, True), (4, 32, 4, False), (5, 50, 4, True),
                                       (7, 56, 9, False)):
        g = np.linspace(0.0, 1.0, cells + 1)
        uv = np.array([(x, y) for y in g for x in g])
        faces = []
        for r in range(cells):
            for c in range(cells):
                a, b, d, e = r * (cells + 1) + c, r * (cells + 1) + c + 1, (r + 1) * (cells + 1) + c, \
                    (r + 1) * (cells + 1) + c + 1
                faces += [[a, b, e], [a, e, d]] if not anti else [[a, b, d], [b, e, d]]
        rec = rasterise(uv, np.array(faces), size, size, samples)
        assert rec.stats["overlapping_samples"] == 0
        assert len(rec) == size * size * samples, (cells, size, samples, size * size * samples - len(rec))


def test_padding_fills_from_nearest_chart_texel_up_to_the_limit():
    img = np.zeros((20, 20, 3))
    valid = np.zeros((20, 20), bool)
    valid[5:8, 5:8] = True
    img[5:8, 5:8] = [1, 2, 3]
    img[7, 7] = [4, 5, 6]
    out, filled = pad(img, valid, padding=3)
    assert filled[2:11, 2:11].all() and not filled[11:, :].any() and not filled[:, 11:].any()
    assert np.all(out[10, 10] == [4, 5, 6])  # the corner texel is the nearest to (10, 10)
    assert np.all(out[0, 0] == 0)  # beyond the padding: background
    assert np.all(out[valid] == img[valid])


def test_padding_plan_matches_the_dense_chessboard_transform():
    # Random charts and far chart texels without hits: the band-only plan fills the same texels as
    # the dense transform (scipy), each from a source at exactly the nearest-hit distance.
    from meshbake.baking.pad import nearest_valid, padding_plan

    rng = np.random.default_rng(7)
    for trial in range(20):
        h, w = rng.integers(8, 90, 2)
        valid = rng.random((h // 4 + 1, w // 4 + 1)) < rng.uniform(0.05, 0.5)
        valid = np.kron(valid, np.ones((4, 4), bool))[:h, :w]
        if not valid.any() or valid.all():
            continue
        inside = rng.random((h, w)) < 0.05
        padding = int(rng.integers(0, 6))
        idx, source, filled = padding_plan(valid, padding, fill_inside=inside)
        dist, _, _ = nearest_valid(valid)
        want = valid | (dist <= padding) | inside
        np.testing.assert_array_equal(filled, want)
        assert len(np.unique(idx)) == len(idx) and valid.reshape(-1)[source].all()
        chess = np.maximum(abs(idx // w - source // w), abs(idx % w - source % w))
        np.testing.assert_array_equal(chess, dist.reshape(-1)[idx])
