import subprocess

import numpy as np
import pytest
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from meshbake.core.errors import MeshbakeError, UsageError
from meshbake.mesh.uv_unwrap import has_uvs, needs_unwrap, unwrap

SIZE, PADDING = 1024, 16


@pytest.fixture(scope="module")
def sphere():
    m = trimesh.creation.icosphere(subdivisions=2)
    # Non-unit, non-computed normals: proves they are carried over, not recomputed.
    rng = np.random.default_rng(0)
    normals = m.vertex_normals * rng.uniform(0.5, 2.0, (len(m.vertices), 1))
    return trimesh.Trimesh(m.vertices, m.faces, vertex_normals=normals, process=False)


@pytest.fixture(scope="module")
def unwrapped(sphere):
    return unwrap(sphere, size=(SIZE, SIZE), padding=PADDING)


def chart_ids(faces, n_vertices):
    """Chart (UV island) of each face: xatlas splits vertices at chart boundaries."""
    rows = np.concatenate([faces[:, 0], faces[:, 1]])
    cols = np.concatenate([faces[:, 1], faces[:, 2]])
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n_vertices, n_vertices))
    return connected_components(graph, directed=False)[1][faces[:, 0]]


def signed_areas(tri):
    d1, d2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    return d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]


def test_geometry_carried_over_exactly(sphere, unwrapped):
    vmap = unwrapped.metadata["unwrap_vmapping"]
    assert len(vmap) == len(unwrapped.vertices) >= len(sphere.vertices)
    assert np.array_equal(unwrapped.vertices, sphere.vertices[vmap])
    assert np.array_equal(vmap[unwrapped.faces], sphere.faces)  # same faces, order, winding
    assert np.array_equal(unwrapped.vertex_normals, sphere.vertex_normals[vmap])
    assert unwrapped is not sphere and not has_uvs(sphere) and has_uvs(unwrapped)


def test_uvs_in_range_nondegenerate_and_consistently_oriented(unwrapped):
    uv = unwrapped.visual.uv
    assert uv.shape == (len(unwrapped.vertices), 2)
    assert uv.min() >= 0.0 and uv.max() <= 1.0
    area = signed_areas(uv[unwrapped.faces] * SIZE)
    assert np.all(np.abs(area) > 1e-3)  # every face gets texels
    # Charts may be mirrored as a whole, but a sign change inside a chart is a fold.
    charts = chart_ids(unwrapped.faces, len(uv))
    for c in np.unique(charts):
        assert len(np.unique(np.sign(area[charts == c]))) == 1


def test_no_two_faces_overlap_in_uv(unwrapped):
    n = 512
    tri = unwrapped.visual.uv[unwrapped.faces] * n
    cover = np.zeros((n, n), np.int32)
    for t in tri:
        lo = np.clip(np.floor(t.min(0)).astype(int), 0, n - 1)
        hi = np.clip(np.ceil(t.max(0)).astype(int), 0, n - 1)
        x, y = np.meshgrid(np.arange(lo[0], hi[0] + 1) + 0.5, np.arange(lo[1], hi[1] + 1) + 0.5)
        p = np.stack([x.ravel(), y.ravel()], 1)
        # Strictly inside all three edges (either orientation): shared edges don't count twice.
        e = [(t[(i + 1) % 3, 0] - t[i, 0]) * (p[:, 1] - t[i, 1])
             - (t[(i + 1) % 3, 1] - t[i, 1]) * (p[:, 0] - t[i, 0]) for i in range(3)]
        inside = ((e[0] > 0) & (e[1] > 0) & (e[2] > 0)) | ((e[0] < 0) & (e[1] < 0) & (e[2] < 0))
        q = p[inside].astype(int)
        cover[q[:, 1], q[:, 0]] += 1
    assert cover.max() == 1
    assert cover.sum() > 0.3 * n * n  # sanity: the charts really fill the atlas


def test_charts_separated_by_padding(unwrapped):
    uv = unwrapped.visual.uv * SIZE
    faces = unwrapped.faces
    charts = chart_ids(faces, len(uv))
    assert unwrapped.metadata["unwrap_info"]["charts"] == len(np.unique(charts))
    # Sample every edge every <= 0.25 texel; Chebyshev distance between charts.
    # Sample each chart's boundary edges (used by one face) every <= 0.25 texel;
    # the closest points of two disjoint charts lie on their boundaries.
    edges = np.stack([faces, np.roll(faces, -1, axis=1)], -1).reshape(-1, 2)
    key, count = np.unique(np.sort(edges, 1), axis=0, return_inverse=True, return_counts=True)[1:]
    boundary = edges[count[key.ravel()] == 1]
    edge_chart = np.repeat(charts, 3)[count[key.ravel()] == 1]
    samples = {}
    for c in np.unique(charts):
        a, b = uv[boundary[edge_chart == c, 0]], uv[boundary[edge_chart == c, 1]]
        k = int(np.ceil(np.abs(b - a).max() / 0.25)) + 1
        s = np.linspace(0, 1, k)[None, :, None]
        samples[c] = (a[:, None] + s * (b - a)[:, None]).reshape(-1, 2)
    keys = list(samples)
    gap = min(cKDTree(samples[i]).query(samples[j], p=np.inf)[0].min()
              for n, i in enumerate(keys) for j in keys[n + 1:])
    assert gap >= PADDING - 0.25


def test_crash_becomes_clear_error(sphere, monkeypatch, xatlas_crashes):
    procs = []
    popen = subprocess.Popen

    def recording_popen(*args, **kwargs):
        procs.append(popen(*args, **kwargs))
        return procs[-1]

    monkeypatch.setattr(subprocess, "Popen", recording_popen)
    with pytest.raises(MeshbakeError) as info:
        unwrap(sphere)
    msg = str(info.value)
    assert "xatlas crashed (signal SIGSEGV)" in msg and f"{len(sphere.faces)} faces" in msg
    assert "\n" not in msg
    assert procs and procs[0].returncode is not None  # reaped: no zombie


@pytest.mark.parametrize("timeout", [0.001, 0.3])  # before start-up / while xatlas runs
def test_timeout_kills_child(monkeypatch, timeout):
    procs = []
    popen = subprocess.Popen

    def recording_popen(*args, **kwargs):
        procs.append(popen(*args, **kwargs))
        return procs[-1]

    monkeypatch.setattr(subprocess, "Popen", recording_popen)
    big = trimesh.creation.icosphere(subdivisions=5)  # ~3 s of xatlas
    with pytest.raises(MeshbakeError, match=r"xatlas did not finish within .* s while unwrapping 20480 faces"):
        unwrap(big, timeout=timeout)
    assert procs and procs[0].returncode is not None


def test_needs_unwrap_modes(unwrapped):
    bare = trimesh.creation.box()
    wrong = trimesh.creation.box()
    wrong.visual = trimesh.visual.TextureVisuals(uv=np.zeros((3, 2)))  # box has 8 vertices
    assert not has_uvs(bare) and not has_uvs(wrong) and has_uvs(unwrapped)
    assert needs_unwrap(bare, "auto") and needs_unwrap(wrong, "auto")
    assert not needs_unwrap(unwrapped, "auto")
    for m in (bare, unwrapped):
        assert needs_unwrap(m, "always")
        assert not needs_unwrap(m, "never")
    with pytest.raises(UsageError):
        needs_unwrap(bare, "sometimes")
