"""Regression tests for issue 17 (timings, UDIM on wrapped UVs, overlap and coverage warnings,
decimation short of its target, a merged glTF scene, the CLI's usage errors)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import trimesh
from analytic import flat_grid, heightfield_mesh
from helpers import glb_bytes

import meshbake

DATA = Path(__file__).resolve().parent.parent / "data"


@pytest.fixture(scope="module")
def plate():
    return heightfield_mesh(40)


def _low(vertices, faces, uv):
    n = np.tile([0.0, 0.0, 1.0], (len(vertices), 1))
    return trimesh.Trimesh(np.asarray(vertices, float), np.asarray(faces), vertex_normals=n, process=False,
                           visual=trimesh.visual.TextureVisuals(uv=np.asarray(uv, float)))


# 3. overlapping UVs: each sample counted once, with its texels and faces

def test_overlap_counts_each_sample_once(plate):
    # Three coincident triangles, all with UVs (0,0) (1,0) (0,1): every sample is covered three times.
    tri_v = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]
    tri_uv = [[0, 0], [1, 0], [0, 1]]
    low = _low(tri_v * 3, np.arange(9).reshape(3, 3), tri_uv * 3)
    r = meshbake.bake(plate, low, size=32, samples=1, maps=("normal",), padding=2, threads=1)
    (w,) = [w for w in r.report["warnings"] if w.startswith("overlapping UVs")]
    count = int(re.search(r"(\d+) of (\d+) samples", w).group(1))
    # Ground truth: texel centres (c + .5, r + .5) / 32 with u + v < 1 are c < r (496), and at most
    # the 32 on the diagonal u + v = 1 besides.
    assert 496 <= count <= 528
    assert count == r.report["samples"]  # all samples overlap, none counted twice
    assert f"({count} texels)" in w
    assert "faces involved include 0, 1, 2" in w


# 5. very low UV coverage

def test_low_coverage_warns_with_the_figure(plate):
    low = _low([[0.1, 0.1, 0], [0.2, 0.1, 0], [0.1, 0.2, 0]], [[0, 1, 2]], [[0.1, 0.1], [0.2, 0.1], [0.1, 0.2]])
    r = meshbake.bake(plate, low, size=64, samples=1, maps=("normal",), padding=2, threads=1)
    (w,) = [w for w in r.report["warnings"] if "low UV coverage" in w]
    # The triangle's UV area is 0.005: about 0.5% of the texels (20 of 4096).
    pct = float(re.search(r"cover ([\d.]+)%", w).group(1))
    assert 0.3 <= pct <= 0.7
    assert "of 4096)" in w


def test_full_coverage_does_not_warn(plate):
    r = meshbake.bake(plate, flat_grid(3), size=32, samples=1, maps=("normal",), padding=2, threads=1)
    assert not any("coverage" in w for w in r.report["warnings"])
    assert not any("overlapping" in w for w in r.report["warnings"])


# 7. usage errors: one "meshbake: error:" prefix

def test_unrecognised_argument_has_one_prefix(capsys):
    from meshbake_cli.main import main

    assert main(["bake", "a", "b", "-o", "out", "--bogus"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "meshbake: error: unrecognized arguments: --bogus"


def test_sub_command_error_names_the_command_once(capsys):
    from meshbake_cli.main import main

    assert main(["bake", "a", "b", "-o", "out", "--samples", "3"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("meshbake: error: bake: argument --samples")
    assert err.count("meshbake") == 1


# 6. a glTF scene of several mesh nodes merged into one mesh warns once

def _glb(path, nodes):
    """A GLB of ``nodes`` mesh nodes, each a unit-square quad at height z, x shifted by its index."""
    pos = np.array([[0, 0, 0], [0.5, 0, 0], [0.5, 1, 0], [0, 1, 0]], "<f4")
    idx = np.array([0, 1, 2, 0, 2, 3], "<u2")
    binary = pos.tobytes() + idx.tobytes() + b"\0\0\0\0"
    doc = {"asset": {"version": "2.0"}, "buffers": [{"byteLength": len(binary)}],
           "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 48},
                           {"buffer": 0, "byteOffset": 48, "byteLength": 12}],
           "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
                          "min": [0, 0, 0], "max": [0.5, 1, 0]},
                         {"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"}],
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
           "nodes": [{"mesh": 0, "name": f"part{i}", "translation": [0.5 * i, 0, 0.02]} for i in range(nodes)],
           "scenes": [{"nodes": list(range(nodes))}], "scene": 0}
    path.write_bytes(glb_bytes(doc, binary))
    return path


def test_two_node_glb_warns_once_in_cli_and_report(tmp_path, capsys):
    import json

    from meshbake_cli.main import main

    high = _glb(tmp_path / "two_high.glb", 2)
    low = tmp_path / "two_low.obj"
    flat_grid(3).export(low)
    out = tmp_path / "out"
    assert main(["bake", str(high), str(low), "-o", str(out), "--size", "16", "--samples", "1",
                 "--maps", "normal", "--padding", "1", "--threads", "1"]) == 0
    err = capsys.readouterr().err
    expected = "two_high.glb: 2 nodes merged into one mesh (bake groups: --match)"
    assert err.count(expected) == 1, err
    report = json.loads((out / "two_report.json").read_text())
    assert report["warnings"].count(expected) == 1


def test_one_node_glb_does_not_warn(tmp_path):
    import warnings

    from meshbake.io.load import load_mesh

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mesh = load_mesh(_glb(tmp_path / "one.glb", 1))
    assert len(mesh.faces) == 2


# 4. --decimate short of its target warns; an unwrap failure after it gives advice that applies

def _tetrahedra(n=500):
    """``n`` disjoint small tetrahedra: closed parts of 4 triangles each, so at least 4 n triangles remain."""
    base = np.column_stack([np.arange(n) % 25, np.arange(n) // 25, np.zeros(n)]).astype(float)
    t = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]]) * 0.3
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return trimesh.Trimesh((base[:, None] + t[None]).reshape(-1, 3),
                           (f[None] + 4 * np.arange(n)[:, None, None]).reshape(-1, 3), process=False)


def test_decimate_short_of_target_warns_with_both_counts():
    from meshbake.remesh.decimate import decimate

    d = decimate(_tetrahedra(), faces=500).metadata["decimate"]
    assert d["faces_out"] == 2000  # 500 closed parts of 4 triangles: nothing can collapse
    (w,) = d["warnings"]
    assert "2,000 triangles" in w and "500 asked" in w and "500 separate parts" in w


def test_decimate_reaching_target_does_not_warn():
    from meshbake.remesh.decimate import decimate

    d = decimate(trimesh.creation.icosphere(3), faces=200).metadata["decimate"]
    assert d["faces_out"] <= 210 and d["warnings"] == []


def test_unwrap_failure_of_a_decimated_low_suggests_size_and_padding(xatlas_crashes):
    from meshbake.core.errors import MeshbakeError

    with pytest.raises(MeshbakeError) as exc:
        meshbake.bake(trimesh.creation.icosphere(2), None, decimate=100, size=32, maps=("normal",))
    msg = str(exc.value)
    assert "--size" in msg and "--padding" in msg and "--unwrap never" not in msg


# 1. timings_s: wall time per stage, adding up to the total

def _check_timings(t):
    stages = {k: v for k, v in t.items() if k != "total"}
    assert all(v >= 0 for v in stages.values()), t
    assert max(stages.values()) <= t["total"], t
    assert abs(sum(stages.values()) - t["total"]) <= 0.05 * t["total"], t


@pytest.mark.parametrize("threads", [1, 2])
def test_ao_bake_stages_add_up_to_total(plate, threads):
    r = meshbake.bake(plate, flat_grid(3), size=64, samples=1, maps=("normal", "ao"), ao_rays=8, padding=2,
                      threads=threads)
    t = r.report["timings_s"]
    assert {"load", "rasterise", "cast", "map_rays", "encode", "pad", "other"} <= set(t)
    _check_timings(t)


@pytest.mark.parametrize("threads", [1, 2])
def test_writing_a_bake_stays_within_its_threads(plate, tmp_path, monkeypatch, threads):
    """--threads bounds the PNG encoding too: one thread encodes in the calling thread, no pool."""
    import concurrent.futures

    r = meshbake.bake(plate, flat_grid(3), size=16, samples=1, maps=("normal", "height"), padding=1,
                      threads=threads)
    made = []
    real = concurrent.futures.ThreadPoolExecutor
    monkeypatch.setattr(concurrent.futures, "ThreadPoolExecutor", lambda n, *a, **k: made.append(n) or real(n))
    r.save(tmp_path)
    assert made == ([] if threads == 1 else [2])
    assert any(tmp_path.glob("*_normal.png"))


def test_concurrent_bands_are_not_double_counted():
    """Two threads each 0.2 s in one stage at the same time: 0.2 s of wall time, not 0.4."""
    import threading
    import time

    from meshbake.baking.bands import Timer

    timer, start = Timer(), time.perf_counter()

    def band():
        time.sleep(0.2)
        timer.add_thread("cast", 0.2)

    with timer.parallel():
        workers = [threading.Thread(target=band) for _ in range(2)]
        [w.start() for w in workers]
        [w.join() for w in workers]
    t = timer.report(start)
    assert 0.19 <= t["cast"] <= t["total"] < 0.35
    _check_timings(t)


def test_saved_report_total_covers_the_write(plate, tmp_path):
    import json

    r = meshbake.bake(plate, flat_grid(3), size=32, samples=1, maps=("normal",), padding=2, threads=1)
    r.save(tmp_path, "plate")
    r.save(tmp_path / "again" if (tmp_path / "again").mkdir() is None else tmp_path, "plate")
    t = json.loads((tmp_path / "again" / "plate_report.json").read_text())["timings_s"]
    _check_timings(t)


# 2. UVs past 1 are UDIM tiles only when laid out as tiles

def _strips(uv_of):
    """The unit plate at z = 0 cut into 6 strips along x, each its own chart; ``uv_of(k, x, y)``."""
    v, f, uv = [], [], []
    for k in range(6):
        x0, x1 = k / 6, (k + 1) / 6
        quad = np.array([[x0, 0, 0], [x1, 0, 0], [x1, 1, 0], [x0, 1, 0]])
        f += [[4 * k, 4 * k + 1, 4 * k + 2], [4 * k, 4 * k + 2, 4 * k + 3]]
        v += quad.tolist()
        uv += [uv_of(k, x, y) for x, y, _ in quad]
    return _low(v, f, uv)


def test_repeating_box_layout_bakes_one_map(plate):
    # BoxTextured's layout: strip k fills u in [k, k + 1] (u from 0 to 6); wrapped, all strips coincide.
    low = _strips(lambda k, x, y: [k + (x * 6 - k), y])
    r = meshbake.bake(plate, low, size=32, samples=1, maps=("normal",), padding=2, threads=1)
    assert "udim" not in r.report and not r.tiles
    (w,) = [w for w in r.report["warnings"] if "not as UDIM tiles" in w]
    assert "coincide once wrapped" in w and "100%" in w
    assert r.report["coverage"] > 0.95  # every strip baked, wrapped into [0, 1]


def test_udim_tiles_packed_with_different_charts_split(plate):
    # A real UDIM set: tile 1001 holds strips 0-2 side by side, tile 1002 strips 3-5 stacked in v, each
    # with gaps, as a packer leaves them; wrapped, the two tiles overlap but do not repeat one another.
    def uv(k, x, y):
        j, t = k % 3, (x * 6 - k)  # the strip's place in its tile, and across the strip 0..1
        if k < 3:
            return [(j + 0.1 + 0.7 * t) / 3, 0.05 + 0.9 * y]
        return [1.05 + 0.9 * y, (j + 0.1 + 0.7 * t) / 3]

    low = _strips(uv)
    r = meshbake.bake(plate, low, size=32, samples=1, maps=("normal",), padding=2, threads=1)
    assert r.report["udim"]["tiles"] == [1001, 1002]


def test_gltf_low_never_splits():
    from meshbake.mesh.udim import plan

    low = _strips(lambda k, x, y: [x + (k >= 3), y])  # a proper two-tile layout ...
    p = plan(low.visual.uv, low.faces, "auto", "box.glb")  # ... but from a glTF file: UVs wrap
    assert p.tiles == [] and p.wrap and "glTF" in p.warnings[0]


def test_chart_across_tiles_is_not_udim():
    from meshbake.mesh.udim import plan

    floor = flat_grid(4, uv=flat_grid(4).visual.uv * 3)  # one chart, u and v 0..3: a tiling floor
    p = plan(floor.visual.uv, floor.faces, "auto", "floor.obj")
    assert p.tiles == [] and "across a tile border" in p.reason
    assert plan(floor.visual.uv, floor.faces, "on", "floor.obj").tiles == [1001, 1002, 1003, 1011, 1012, 1013,
                                                                          1021, 1022, 1023]


def test_proper_two_tile_layout_still_splits(plate):
    # Strips 0-2 in tile 1001 at u 0..0.5, strips 3-5 in tile 1002 at local u 0.5..1: no overlap wrapped.
    low = _strips(lambda k, x, y: [x + (k >= 3), y])
    r = meshbake.bake(plate, low, size=32, samples=1, maps=("normal",), padding=2, threads=1)
    assert r.report["udim"]["tiles"] == [1001, 1002]
    assert r.report["udim"]["reason"] == "UVs laid out as tiles"
    assert not any("not as UDIM tiles" in w for w in r.report["warnings"])


def test_obj_uvs_just_past_the_edge_bake_as_in_0_2(tmp_path):
    """Spot's low has 4 faces whose UVs dip below u = 0: one map, no warning, those slivers unbaked (as before)."""
    from meshbake.mesh.udim import plan

    low = meshbake.load_mesh(DATA / "spot_low.obj")
    p = plan(low.visual.uv, low.faces, "auto", "spot_low.obj")
    assert p.tiles == [] and not p.wrap and p.warnings == []
    assert plan(low.visual.uv, low.faces, "auto", "spot_low.glb").wrap  # glTF: the sampler repeats
