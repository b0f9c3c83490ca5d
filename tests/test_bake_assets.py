"""Bakes of the bundled real asset (Spot, public domain) and of a cage."""

from pathlib import Path

import numpy as np
import trimesh
from analytic import angle_deg, decode_rgb, decode_tangent_space, glb_texel_frames, smooth_sphere, unit
from helpers import assert_valid_gltf

import meshbake
from meshbake.io.gltf import read_glb
from meshbake.io.png import read_png

DATA = Path(__file__).resolve().parent.parent / "data"


def test_spot_baked_onto_itself_is_flat():
    # Real authored UVs with seams and mirrored charts: the flat map is the strongest check.
    low = meshbake.load_mesh(DATA / "spot_low.obj")
    result = meshbake.bake(low, low, size=256, samples=1, maps=("normal", "height"))
    assert result.report["hit_fraction"] > 0.999
    hit = result.valid
    err = angle_deg(result.maps["normal"][hit], np.array([0.0, 0.0, 1.0]))
    assert np.percentile(err, 99.9) < 0.1
    assert np.abs(result.maps["height"][hit]).max() < 1e-4


def test_spot_high_round_trip_through_glb(tmp_path):
    result = meshbake.bake(DATA / "spot_high.ply", DATA / "spot_low.obj", size=256, samples=4)
    assert result.report["hit_fraction"] > 0.999
    files = result.save(tmp_path)
    assert files["glb"].name == "spot.glb"
    assert_valid_gltf(files["glb"])
    glb = read_glb(files["glb"])
    rows, cols, P, N, T, w = glb_texel_frames(glb, 256, 256)
    ts, _ = read_png(files["normal"])
    obj, _ = read_png(files["object_normal"])
    err = angle_deg(decode_tangent_space(decode_rgb(ts[rows, cols]), N, T, w), decode_rgb(obj[rows, cols]))
    assert np.median(err) < 0.3 and np.percentile(err, 99) < 2.0
    # Authored UVs and positions reach the GLB unchanged (t = 1 - v).
    low = meshbake.load_mesh(DATA / "spot_low.obj")
    assert len(glb["POSITION"]) >= len(low.vertices)
    assert np.allclose(np.unique(glb["POSITION"], axis=0), np.unique(low.vertices.astype(np.float32), axis=0))


def test_cage_bake_matches_sphere_normals():
    ico = trimesh.creation.icosphere(subdivisions=2)
    low = trimesh.Trimesh(ico.vertices * 0.98, ico.faces, process=False)
    cage = trimesh.Trimesh(ico.vertices * 1.05, ico.faces, process=False)
    result = meshbake.bake(smooth_sphere(5), low, cage=cage, size=256, samples=1,
                           maps=("object_normal", "height"))
    assert result.report["ray_distance_source"] == "cage"
    assert result.report["hit_fraction"] > 0.999
    # Rays run from the cage toward the low point; on a sphere that is radial, so the hit's
    # normal is the direction of the low point itself.
    from meshbake.mesh.raster import rasterise

    low_out = result.low
    rec = rasterise(low_out.visual.uv, low_out.faces, 256, 256, 1)
    p = np.einsum("nk,nkc->nc", rec.bary, low_out.vertices[low_out.faces[rec.face]])
    got = result.maps["object_normal"].reshape(-1, 3)[rec.texel]
    err = angle_deg(got, unit(p))
    assert np.percentile(err, 99) < 0.5
    h = result.maps["height"].reshape(-1)[rec.texel]
    # Height along the ray normal from the low to the unit sphere: about 1 - |p|.
    assert np.abs(h - (1.0 - np.linalg.norm(p, axis=1))).max() < 0.01


def test_prepared_high_gives_the_same_bake():
    high = smooth_sphere(4)
    low = trimesh.Trimesh(*(lambda s: (s.vertices, s.faces))(trimesh.creation.icosphere(subdivisions=1)),
                          process=False)
    low = meshbake.unwrap(meshbake.load_mesh(low), size=(64, 64))
    prepared = meshbake.prepare_high(high)
    a = meshbake.bake(high, low, size=64, samples=4, maps=("normal", "height"))
    for _ in range(2):  # reused, not consumed
        b = meshbake.bake(prepared, low, size=64, samples=4, maps=("normal", "height"))
        for name in ("normal", "height"):
            assert np.array_equal(a.maps[name], b.maps[name])
    assert b.report["high"]["faces"] == len(high.faces)


def test_thread_count_does_not_change_the_maps():
    kw = dict(size=128, samples=4, maps=("normal", "object_normal", "height"))
    one = meshbake.bake(DATA / "spot_high.ply", DATA / "spot_low.obj", threads=1, **kw)
    two = meshbake.bake(DATA / "spot_high.ply", DATA / "spot_low.obj", threads=2, **kw)
    for name in kw["maps"]:
        assert np.array_equal(one.maps[name], two.maps[name])
    assert one.report["rays"] == two.report["rays"]
