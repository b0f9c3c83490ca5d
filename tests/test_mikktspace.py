"""MikkTSpace tangents against Blender's, its rules on hand-made cases, and bakes decoded as an engine would."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
from analytic import decode_rgb, decode_tangent_space, flat_grid, heightfield_mesh, swirled_grid, texel_owners, unit

import meshbake
from meshbake.io.gltf import read_glb
from meshbake.io.png import read_png
from meshbake.mesh.mikktspace import corner_groups, corner_tangents
from meshbake.mesh.tangent_space import split_handedness, split_tangent_space, tangent_frames

DATA = Path(__file__).parent / "data" / "mikktspace"
ASSETS = Path(__file__).resolve().parent.parent / "data"
BLENDER = sorted(p.stem.replace("_mikktspace", "") for p in DATA.glob("*_mikktspace.npz"))


def angle(a, b):
    """Degrees between rows, accurate for tiny angles (atan2, not acos)."""
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1)))


def test_all_six_blender_meshes_are_here():
    assert BLENDER == ["NormalTangentMirrorTest", "NormalTangentTest", "hard_cube", "spot", "swirl_grid",
                       "uv_sphere"]


# Measured against the Blender reference (float32 tangents, so ~3e-6 degrees is its own rounding): mean error
# 1.4e-6 to 3.8e-6 degrees, max 5e-6 to 1.8e-5 (hard_cube exactly 0); uv_sphere's max, 1.6e-3, is the one
# welded vertex on the UV seam beside the pole. The bounds are a few times those.
MEAN_DEG = 1e-5
MAX_DEG = {"uv_sphere": 5e-3}


@pytest.mark.parametrize("name", BLENDER)
def test_matches_blender(name):
    d = np.load(DATA / f"{name}_mikktspace.npz")
    got = corner_tangents(d["position"], d["normal"], d["uv"])
    uv = d["uv"].astype(np.float64)
    e1, e2 = uv[1::3] - uv[0::3], uv[2::3] - uv[0::3]
    healthy = np.repeat(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] != 0, 3)
    err = angle(got[healthy, :3], d["tangent"][healthy].astype(np.float64))
    assert err.mean() <= MEAN_DEG and err.max() <= MAX_DEG.get(name, 5e-5), (err.mean(), err.max())
    assert np.array_equal(got[:, 3], d["sign"].astype(np.float64))


def test_lengyel_is_not_what_blender_computes():
    # The comparison above can fail: meshbake's per-vertex Lengyel frames miss it on spot.
    d = np.load(DATA / "spot_mikktspace.npz")
    n = len(d["position"])
    lengyel = tangent_frames(d["position"], d["normal"], d["uv"], np.arange(n).reshape(-1, 3))
    assert angle(lengyel[:, :3], d["tangent"].astype(np.float64)).mean() > 0.1


def corners(positions, uv, faces, normal=(0.0, 0.0, 1.0)):
    """Per-corner arrays of a triangle list (normals all ``normal``)."""
    c = np.asarray(faces).reshape(-1)
    p, t = np.asarray(positions, float)[c], np.asarray(uv, float)[c]
    return p, np.tile(normal, (len(c), 1)), t


# A fan of four triangles around the centre vertex 0 of a unit square.
FAN_P = [[0.5, 0.5, 0], [0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]
FAN_F = [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1]]


def test_fan_tangent_is_the_angle_weighted_mean():
    # Corner angles 60, 90, 100 and 110 degrees at the centre and a UV map bent differently on
    # each triangle: the centre's tangent is sum(angle_k * unit(dP/du_k)), normalised.
    at = np.radians([0, 60, 150, 250])
    ring = np.column_stack([np.cos(at), np.sin(at), np.zeros(4)])
    positions = np.vstack([[0, 0, 0], ring])
    uv_at, uv_r = np.radians([0, 80, 200, 260]), np.array([0.4, 0.15, 0.4, 0.2])
    uv = np.vstack([[0.5, 0.5], 0.5 + uv_r[:, None] * np.column_stack([np.cos(uv_at), np.sin(uv_at)])])
    faces = [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1]]
    got = corner_tangents(*corners(positions, uv, faces))
    dpdu = []
    for f in faces:  # [dP/du dP/dv] = [e1 e2] [d1 d2]^-1, solved here directly
        e = (positions[f[1:]] - positions[f[0]]).T
        d = (uv[f[1:]] - uv[f[0]]).T
        dpdu.append(unit((e @ np.linalg.inv(d))[:, 0]))
    weights = np.radians([60, 90, 100, 110])
    expected = unit(np.sum(weights[:, None] * np.array(dpdu), axis=0))
    assert np.all(got[0::3, 3] == 1)
    assert angle(got[0::3, :3], expected).max() < 0.01
    assert angle(unit(np.mean(dpdu, axis=0)), expected) > 1.0  # the weights matter here


def test_orientation_splits_a_vertex_into_groups():
    # A mirror seam down the middle of a grid (UVs continuous across it): at the seam vertices
    # the corners left of it form one group (+1, T = +x), those right of it another (-1, T = -x).
    mesh = flat_grid(5)
    x, y = mesh.vertices[:, 0], mesh.vertices[:, 1]
    mesh = flat_grid(5, uv=np.column_stack([np.where(x <= 0.5, x, 1.0 - x), y]))
    c = mesh.faces.reshape(-1)
    got = corner_tangents(mesh.vertices[c], mesh.vertex_normals[c], mesh.visual.uv[c])
    right = np.repeat(mesh.vertices[mesh.faces].mean(axis=1)[:, 0] > 0.5, 3)
    assert np.all(got[right, 3] == -1) and np.all(got[~right, 3] == 1)
    assert np.allclose(got[right, :3], [-1, 0, 0]) and np.allclose(got[~right, :3], [1, 0, 0])


def test_degenerate_uv_triangle_joins_the_first_group_that_reaches_it():
    # Triangle 1 has no UV area (it groups with anything); triangle 0 preserves orientation,
    # 2 and 3 mirror it. At the centre, 1 joins the group of whichever comes first in corner order.
    uv = np.array([[0, 0], [0, -1], [1, 0], [2, 0], [1, -1]], dtype=float)
    p, n, t = corners(FAN_P, uv, FAN_F)
    got = corner_tangents(p, n, t)
    assert list(got[0::3, 3]) == [1, 1, -1, -1]
    assert np.array_equal(got[3], got[0])  # triangle 0 came first
    order = [2, 3, 0, 1]  # now the mirrored triangle 2 comes first; triangle 1 is last
    got = corner_tangents(*(a.reshape(4, 3, -1)[order].reshape(12, -1) for a in (p, n, t)))
    assert list(got[0::3, 3]) == [-1, -1, 1, -1]
    assert np.array_equal(got[9], got[0])


def test_degenerate_uv_triangle_bridges_two_fans_of_one_orientation():
    # An open fan 0 | 1 | 2 where triangle 1 has no UV area: 0 and 2 meet only through it, and
    # still form one group at the centre (one frame for all three corners there).
    uv = np.array([[0, 0], [0, -1], [1, 0], [2, 0], [1, 1]], dtype=float)
    got = corner_tangents(*corners(FAN_P, uv, FAN_F[:3]))
    assert list(got[0::3, 3]) == [1, 1, 1]
    assert np.array_equal(got[0], got[3]) and np.array_equal(got[0], got[6])
    alone = [corner_tangents(*corners(FAN_P, uv, [f]))[0] for f in (FAN_F[0], FAN_F[2])]
    assert angle(alone[0][:3], alone[1][:3]) > 10  # apart, the two would differ


def test_non_manifold_edge_pairs_in_triangle_order():
    # Three triangles on edge a-b: 0 runs a->b, 1 and 2 run b->a. The first b->a one (in
    # triangle order) becomes 0's neighbour, so at a, 0 shares a group with it, not with the other.
    positions = [[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, -1, 0], [0.5, -0.5, 0.8]]
    uv = [[0, 0], [1, 0], [0.5, 1], [0.5, -1], [0.3, -0.6]]
    tris = {0: [0, 1, 2], 1: [1, 0, 3], 2: [1, 0, 4]}
    for order, partner in (((0, 1, 2), 1), ((0, 2, 1), 2)):
        _, group = corner_groups(*corners(positions, uv, [tris[k] for k in order]))
        at_a = dict(zip(order, group[[0, 4, 7]]))  # corner of vertex a in each triangle
        other = ({1, 2} - {partner}).pop()
        assert at_a[0] == at_a[partner] != at_a[other]


def test_unreachable_and_degenerate_triangles_get_the_reference_defaults():
    # All UVs zero: no triangle is good, nothing forms a group: T = (1, 0, 0), sign -1.
    p, n, t = corners(FAN_P, np.zeros((5, 2)), FAN_F)
    got = corner_tangents(p, n, t)
    assert np.array_equal(got, np.tile([1.0, 0, 0, -1], (12, 1)))
    assert corner_tangents(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 2))).shape == (0, 4)
    # A triangle with two equal positions copies the frame of the vertex's first healthy corner.
    faces = FAN_F + [[0, 1, 1]]
    uv = np.array(FAN_P)[:, :2]
    p, n, t = corners(FAN_P, uv, faces)
    got = corner_tangents(p, n, t)
    assert np.array_equal(got[12], got[0]) and np.array_equal(got[13], got[1])


def test_split_tangent_space_splits_only_where_corners_differ():
    # The mirror seam again: the 5 seam vertices need two frames each.
    mesh = flat_grid(5)
    x, y = mesh.vertices[:, 0], mesh.vertices[:, 1]
    mesh = flat_grid(5, uv=np.column_stack([np.where(x <= 0.5, x, 1.0 - x), y]))
    new, vmap, frames = split_tangent_space(mesh)
    assert len(new.vertices) == len(mesh.vertices) + 5
    for a, b in ((new.vertices, mesh.vertices), (new.vertex_normals, mesh.vertex_normals),
                 (new.visual.uv, mesh.visual.uv)):
        assert np.array_equal(a, np.asarray(b)[vmap])
    corner = corner_tangents(new.vertices[new.faces.reshape(-1)], new.vertex_normals[new.faces.reshape(-1)],
                             new.visual.uv[new.faces.reshape(-1)])
    assert np.array_equal(frames[new.faces.reshape(-1)], corner)  # each vertex carries its corners' frame
    plain, _, _ = split_tangent_space(flat_grid(5))
    assert len(plain.vertices) == 25


def test_lengyel_option_is_the_old_method_exactly():
    mesh = swirled_grid(6)
    new, vmap, frames = split_tangent_space(mesh, "lengyel")
    old, old_map = split_handedness(mesh)
    assert np.array_equal(vmap, old_map) and np.array_equal(new.faces, old.faces)
    assert np.array_equal(frames, tangent_frames(old.vertices, old.vertex_normals, old.visual.uv, old.faces))
    with pytest.raises(ValueError, match="mikktspace, lengyel or file"):
        meshbake.tangents(mesh, method="mikk")
    with pytest.raises(meshbake.UsageError, match="tangents must be one of mikktspace, lengyel"):
        meshbake.bake(mesh, mesh, size=16, tangents="blender")


# --- bakes decoded with MikkTSpace recomputed from the GLB, as Blender, Unity and Unreal do ---

def engine_decode(glb_path, normal_png, size, margin=1.0):
    """Decode a baked map at the texel centres at least ``margin`` texels inside a UV triangle, with
    tangents recomputed from the GLB's positions, normals and UVs (its TANGENT is not read)."""
    g = read_glb(glb_path)
    faces = g["indices"]
    uv = g["TEXCOORD_0"].astype(np.float64)
    uv[:, 1] = 1.0 - uv[:, 1]
    c = faces.reshape(-1)
    frames = corner_tangents(g["POSITION"][c], g["NORMAL"][c], uv[c]).reshape(-1, 3, 4)
    idx, owner, b = texel_owners(uv, faces, size, size)
    # Distance to the nearest edge in texels: b_k * (2 area) / |edge opposite k|, in texel units.
    tri = uv[faces[owner]] * size
    edge = np.linalg.norm(np.roll(tri, -1, axis=1) - np.roll(tri, 1, axis=1), axis=2)
    d1, d2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    area2 = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])
    inside = (b * area2[:, None] / edge).min(axis=1) >= margin
    idx, owner, b = idx[inside], owner[inside], b[inside]
    N = np.einsum("nk,nkc->nc", b, g["NORMAL"][faces[owner]].astype(np.float64))
    T = np.einsum("nk,nkc->nc", b, frames[owner, :, :3])
    w = frames[owner, 0, 3]
    ts, _ = read_png(normal_png)
    rows, cols = idx // size, idx % size
    return rows, cols, decode_tangent_space(decode_rgb(ts[rows, cols]), N, T, w)


def assert_engine_agrees(files, size, mean=0.01, p99=0.05):
    rows, cols, decoded = engine_decode(files["glb"], files["normal"], size)
    obj, _ = read_png(files["object_normal"])
    err = angle(decoded, decode_rgb(obj[rows, cols]))
    assert len(err) > 1000
    return err.mean() <= mean and np.percentile(err, 99) <= p99, (err.mean(), np.percentile(err, 99))


KW = dict(bit_depth=16, maps=("normal", "object_normal"), padding=2)  # default samples (4)


def test_turning_uv_plane_decodes_in_engines(tmp_path):
    high = heightfield_mesh(200)
    baked = meshbake.bake(high, swirled_grid(12), size=192, **KW)
    assert baked.report["settings"]["tangents"] == "mikktspace"
    ok, figures = assert_engine_agrees(baked.save(tmp_path / "m", stem="swirl"), 192)
    assert ok, figures
    # The check discriminates: the Lengyel bake, decoded with MikkTSpace, misses it.
    lengyel = meshbake.bake(high, swirled_grid(12), size=192, tangents="lengyel", **KW)
    assert lengyel.report["settings"]["tangents"] == "lengyel"
    assert not assert_engine_agrees(lengyel.save(tmp_path / "l", stem="swirl"), 192)[0]


def test_spot_decodes_in_engines(tmp_path):
    baked = meshbake.bake(ASSETS / "spot_high.ply", ASSETS / "spot_low.obj", size=256, **KW)
    ok, figures = assert_engine_agrees(baked.save(tmp_path), 256)
    assert ok, figures


# --- the option on the command line, in meshbake.toml and in the preview ---

def test_cli_bake_and_batch_take_the_option(tmp_path):
    import json

    from helpers import assert_one_line_error, run_cli

    from meshbake import batch
    from meshbake.core.errors import UsageError

    heightfield_mesh(30).export(tmp_path / "plate_high.ply")
    swirled_grid(4).export(tmp_path / "plate_low.obj")
    pair = (tmp_path / "plate_high.ply", tmp_path / "plate_low.obj")
    for given, expected in (((), "mikktspace"), (("--tangents", "lengyel"), "lengyel")):
        out = tmp_path / f"out_{expected}"
        proc = run_cli("bake", *pair, "-o", out, "--size", "32", "--maps", "normal", *given)
        assert proc.returncode == 0, proc.stderr
        assert json.loads((out / "plate_report.json").read_text())["settings"]["tangents"] == expected
        assert f"{expected} tangents" in proc.stderr
    assert_one_line_error(run_cli("bake", *pair, "-o", tmp_path / "x", "--tangents", "blender"), 2, "blender")
    assets = tmp_path / "assets"
    assets.mkdir()
    for p in pair:
        (assets / p.name).write_bytes(p.read_bytes())
    (assets / "meshbake.toml").write_text('tangents = "lengyel"\n')
    (job,) = batch.plan(assets, tmp_path / "batch_out")
    assert job.settings["tangents"] == "lengyel"
    (job,) = batch.plan(assets, tmp_path / "batch_out", options={"tangents": "mikktspace"})
    assert job.settings["tangents"] == "mikktspace"
    from meshbake_cli.batch_cmd import given_bake_options
    from meshbake_cli.main import build_parser

    args = build_parser().parse_args(["batch", "A", "-o", "O", "--tangents", "lengyel"])
    assert given_bake_options(args) == {"tangents": "lengyel"}  # only when given: the TOML decides otherwise
    (assets / "meshbake.toml").write_text('tangents = "unity"\n')
    with pytest.raises(UsageError, match="'tangents'.*mikktspace, lengyel"):
        batch.plan(assets, tmp_path / "batch_out")


def test_preview_recomputes_tangents_when_asked(tmp_path):
    from meshbake.io.gltf import write_glb
    from meshbake.preview.scene import prepare
    from meshbake_cli.main import build_parser

    mesh = swirled_grid(6)
    wrong = np.tile([0.0, 1.0, 0.0, 1.0], (len(mesh.vertices), 1))  # a TANGENT no method makes
    write_glb(tmp_path / "m.glb", mesh.vertices, mesh.vertex_normals, mesh.visual.uv, wrong, mesh.faces)
    assert np.allclose(prepare(tmp_path / "m.glb").tangents, wrong)  # default: the file's own
    for method in ("mikktspace", "lengyel"):
        _, _, frames = split_tangent_space(mesh, method)
        assert np.allclose(prepare(tmp_path / "m.glb", tangents=method).tangents, frames, atol=1e-6)
    assert np.allclose(prepare(mesh).tangents, split_tangent_space(mesh)[2])  # no TANGENT: MikkTSpace
    args = build_parser().parse_args(["preview", "m.glb", "--out", "x.png", "--tangents", "lengyel"])
    assert args.tangents == "lengyel"
    with pytest.raises(meshbake.UsageError, match="tangents must be one of mikktspace, lengyel"):
        prepare(mesh, tangents="blender")


def test_cage_follows_the_split_low():
    # The mirror seam splits 5 low vertices; the cage (same topology as the unsplit low) must be
    # split with it, or its rays would start from the wrong points.
    from analytic import bumps, field_normal

    mesh = flat_grid(5)
    x, y = mesh.vertices[:, 0], mesh.vertices[:, 1]
    low = flat_grid(5, uv=np.column_stack([np.where(x <= 0.5, x, 1.0 - x) * 0.9 + 0.05, y * 0.9 + 0.05]))
    cage = flat_grid(5)
    cage.vertices[:, 2] += 0.2
    baked = meshbake.bake(heightfield_mesh(120), low, cage=cage, size=64, samples=1,
                          maps=("object_normal", "height"), padding=0)
    assert len(baked.low.vertices) == 30 and baked.report["ray_distance_source"] == "cage"
    from meshbake.mesh.raster import rasterise

    rec = rasterise(baked.low.visual.uv, baked.low.faces, 64, 64, 1)
    p = np.einsum("nk,nkc->nc", rec.bary, baked.low.vertices[baked.low.faces[rec.face]])
    got = baked.maps["object_normal"].reshape(-1, 3)[rec.texel]
    assert angle(got, field_normal(bumps, p)).mean() < 1.0
    h = baked.maps["height"].reshape(-1)[rec.texel]
    assert np.abs(h - bumps(p[:, 0], p[:, 1])[0]).max() < 2e-3
