"""Skew correction, ray distances that see floating details, the automatic cage (issue 20), on an analytic
hard-surface case (tests/hard_surface_case.py): a rounded box with floating boxes near edges and corners onto a
hard-edged box with one UV island per face. Ground truth is the construction: footprints straight above the face."""

from __future__ import annotations

import hard_surface_case as hs
import numpy as np
import pytest
import trimesh
from PIL import Image

import meshbake
from meshbake.core.errors import InputError, UsageError
from meshbake.io.load import load_mesh

SIZE = 256
MAPS = ["object_normal", "height"]


@pytest.fixture(scope="module")
def case():
    return hs.high_mesh(), hs.low_box()


@pytest.fixture(scope="module")
def auto(case):
    return meshbake.bake(*case, size=SIZE, samples=4, maps=MAPS, padding=2)


def test_skew_auto_lands_details_straight_above_the_face(auto):
    m = hs.measure(auto, SIZE)
    for d in m["details"]:  # 0.25 texel at 1024 = 1/16 texel here
        assert d["offset_texels"] <= 0.25 * SIZE / 1024 and d["iou"] >= 0.9, m
    assert m["misses"] == 0
    assert m["edge_p90_deg"] <= 6.0, m
    assert m["flat_p99_deg"] <= 0.3, m
    assert auto.report["skew"]["applied"] is True


def test_without_skew_the_details_slide(case):
    """The same figures fail with the averaged normals alone (the test can fail), and mesh normals miss."""
    averaged = hs.measure(meshbake.bake(*case, size=SIZE, samples=4, maps=MAPS, padding=2, skew="off"), SIZE)
    assert max(d["offset_texels"] for d in averaged["details"]) > 1.0
    mesh = meshbake.bake(*case, size=SIZE, samples=4, maps=MAPS, padding=2, skew="off", ray_normals="mesh")
    assert mesh.report["misses"] > 0


def test_auto_distance_covers_a_detail_taller_than_the_old_rule(case, auto):
    """Each floating box's top is 0.124 above the low's face: the p99 rule alone starts rays below it."""
    from meshbake.baking.raycast import HighScene
    from meshbake.baking.rays import auto_ray_distance
    from meshbake.mesh.normals import ray_normals

    high, low = case
    base, _ = auto_ray_distance(HighScene.from_mesh(high), low, ray_normals(low))
    top = 0.07 + 0.05 + (hs.HALF - hs.HIGH_HALF)
    assert base < top < auto.report["ray_distance"]
    assert "farthest high point" in auto.report["ray_distance_rule"]
    assert auto.report["ray_distance_source"] == "auto"


def test_smooth_low_bakes_bit_for_bit_with_skew_auto():
    high = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    low = trimesh.creation.icosphere(subdivisions=2, radius=0.98)
    low.visual = trimesh.visual.TextureVisuals(uv=np.column_stack([0.5 + 0.4 * low.vertices[:, 0],
                                                                   0.5 + 0.4 * low.vertices[:, 1]]))
    kw = dict(size=48, samples=1, maps=["normal", "object_normal", "height"], padding=2, unwrap="never")
    a = meshbake.bake(high, low, skew="auto", **kw)
    b = meshbake.bake(high, low, skew="off", **kw)
    assert a.report["skew"] == {"mode": "auto", "applied": False, "reason": "no hard edges on the low"}
    for name in kw["maps"]:
        assert np.array_equal(a.maps[name], b.maps[name]), name


def test_painted_skew_map_all_black_is_face_normals(case, auto, tmp_path):
    """0 everywhere = the face's own normals: the details land as straight as with auto."""
    path = tmp_path / "skew.png"
    Image.fromarray(np.zeros((SIZE, SIZE), np.uint8), "L").save(path)
    r = meshbake.bake(*case, size=SIZE, samples=4, maps=MAPS, padding=2, skew=str(path))
    for d in hs.measure(r, SIZE)["details"]:
        assert d["offset_texels"] <= 0.0625 and d["iou"] >= 0.9
    assert r.report["skew"]["rule"] == "painted map"


@pytest.mark.parametrize("image, needle", [
    (Image.fromarray(np.zeros((32, 32), np.uint8), "L"), "the skew map is 32x32, the bake is 64x64"),
    (Image.fromarray(np.dstack([np.zeros((64, 64), np.uint8), np.full((64, 64), 9, np.uint8),
                                np.zeros((64, 64), np.uint8)]), "RGB"), "must be greyscale"),
    (None, "cannot read the skew map"),
])
def test_bad_skew_map_is_one_line_and_writes_nothing(case, tmp_path, image, needle):
    path = tmp_path / "skew.png"
    if image is None:
        path.write_bytes(b"not a png")
    else:
        image.save(path)
    with pytest.raises(InputError) as err:
        meshbake.bake(*case, size=64, maps=MAPS, skew=str(path))
    assert needle in str(err.value) and str(path) in str(err.value) and "\n" not in str(err.value)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["skew.png"]


def test_skew_option_is_checked():
    with pytest.raises(UsageError, match="skew must be auto, off"):
        meshbake.bake(hs.high_mesh(), hs.low_box(), size=32, skew="sideways")


def test_auto_cage_contains_the_high_and_is_written_back(case, tmp_path):
    high, low = case
    low_path = tmp_path / "box_low.obj"
    low.export(low_path)
    r = meshbake.bake(high, str(low_path), size=64, samples=1, maps=MAPS, padding=2, cage="auto")
    assert r.report["ray_distance_source"] == "auto cage" and r.report["misses"] == 0
    files = r.save(tmp_path / "out")
    cage_path = tmp_path / "out" / "box_cage.obj"
    assert files["cage"] == cage_path and cage_path.is_file()
    cage = load_mesh(str(cage_path), "cage")
    # The cage's faces lie beyond every detail's top (0.124 above the faces) and keep the low's topology.
    top = hs.HALF + 0.07 + 0.05
    assert np.all(np.abs(cage.vertices).max(axis=1) > top)
    again = meshbake.bake(high, str(low_path), cage=str(cage_path), size=64, samples=1, maps=MAPS, padding=2)
    assert again.report["ray_distance_source"] == "cage"
    np.testing.assert_allclose(again.maps["height"], r.maps["height"], atol=1e-4)


def test_cage_of_another_topology_is_refused(case, tmp_path):
    high, low = case
    other = trimesh.creation.icosphere(subdivisions=1, radius=1.3)
    path = tmp_path / "other_cage.obj"
    other.export(path)
    with pytest.raises(UsageError, match="same topology") as err:
        meshbake.bake(high, low, cage=str(path), size=32)
    assert "\n" not in str(err.value)


def test_skew_lattice_follows_the_exact_directions():
    """--skew auto's per-face lattice against the exact rule (the distance to every hard edge) at random
    points: within a fraction of a degree in the band, the side normal beyond it, the averaged normal on
    the hard edges (both sides of an edge alike)."""
    from meshbake.baking.skew import SkewLattice, hard_edges, plan_skew, side_normals
    from meshbake.mesh.interp import CornerTable, dot, normalised
    from meshbake.mesh.normals import ray_normals

    low = load_mesh(hs.low_box(), "low")
    averaged = ray_normals(low, "averaged")
    skew = plan_skew(low, averaged, "auto", 0.15, (256, 256))
    side = side_normals(low, averaged)
    lattice = SkewLattice(skew, low, averaged, side)
    rng = np.random.default_rng(3)
    n = 20000
    face = rng.integers(0, len(low.faces), n)
    bary = rng.dirichlet((1.0, 1.0, 1.0), n).astype(np.float32)
    bary[: n // 10, 0] = 0.0  # a tenth on the edge opposite corner 0
    bary[: n // 10] /= bary[: n // 10].sum(axis=1, keepdims=True)
    a = CornerTable(low.faces, p=low.vertices, n=averaged, m=side).at(face, bary)
    exact = skew.direction(face, bary, a["p"], normalised(a["n"]), a["m"])
    got = lattice.direction(face, bary)
    angle = np.degrees(np.arccos(np.clip(dot(got, exact), -1.0, 1.0)))
    near, _ = skew.weight(face, bary, a["p"])
    far = np.setdiff1d(np.arange(n), near)
    assert len(near) > n // 10 and len(far) > n // 10
    # within the band, to a fraction of a degree; the largest near the box's corners, where the exact
    # field turns fastest (the corner's averaged normal against its edges')
    assert np.quantile(angle[near], 0.99) <= 0.5 and angle.max() <= 6.0, (np.quantile(angle[near], 0.99), angle.max())
    # beyond the band the side normal, but for the lattice cells the band's edge cuts (a smoothstep's tail)
    assert np.mean(angle[far] > 0.01) <= 0.03 and angle[far].max() <= 0.5
    hard, _ = hard_edges(low.faces, np.asarray(low.vertices), np.asarray(low.vertex_normals))
    edge = np.flatnonzero(hard[face[: n // 10], 1])  # on the edge from corner 1 to corner 2, a hard one
    assert len(edge)
    to_avg = np.degrees(np.arccos(np.clip(dot(got[:, edge], normalised(a["n"][:, edge])), -1.0, 1.0)))
    assert to_avg.max() <= 0.1  # the averaged normal, followed along the edge by the lattice


def test_with_a_cage_heights_are_measured_along_the_ray():
    """A flat low, a flat high 0.1 above it, a cage sheared off the normal: each ray runs from the cage point
    to its low point, and the height is the distance along that ray to the high, 0.1 / cos(tilt)."""
    from analytic import flat_grid

    low = flat_grid(4)
    wide = (low.vertices - [0.5, 0.5, 0.0]) * [2.0, 2.0, 1.0] + [0.5, 0.5, 0.1]  # past the sheared rays' reach
    high = trimesh.Trimesh(wide, low.faces, process=False)
    shear = np.array([0.2, 0.0, 0.5])
    cage = trimesh.Trimesh(low.vertices + shear, low.faces, process=False)
    r = meshbake.bake(high, low, cage=cage, size=32, samples=1, maps=["height"], padding=0, skew="off")
    along = 0.1 * np.linalg.norm(shear) / shear[2]
    h = r.maps["height"]
    assert r.report["misses"] == 0
    assert np.abs(h - along).max() <= 1e-4, (h.min(), h.max(), along)
    assert along > 0.1 + 0.007  # not the height along the normal
