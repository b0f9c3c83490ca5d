"""Decimation (issue 14): fidelity against the closed-form bumpy sphere, topology, options, bad input,
``bake --decimate`` and batch ``auto_low``.

Ground truth never comes from the decimator: distances are measured to the analytic surface
r(u) = 1 + A sin(12 x) sin(12 y) sin(12 z) (u = (x, y, z) a unit direction), genus and border
counts are those of the shapes built, and manifoldness is cross-checked with trimesh.
"""

from __future__ import annotations

import importlib
import json
import sys

import numpy as np
import pytest
import trimesh
from analytic import flat_grid, heightfield_mesh

import meshbake
from meshbake.baking.raycast import HighScene
from meshbake.core.errors import InputError, MeshbakeError, UsageError
from meshbake.mesh.topology import clean_faces, describe
from meshbake_cli.main import main

AMP = 0.01
decimate_module = importlib.import_module("meshbake.remesh.decimate")  # ``meshbake.remesh.decimate`` is the function


def radius(u):
    return 1.0 + AMP * np.sin(12 * u[:, 0]) * np.sin(12 * u[:, 1]) * np.sin(12 * u[:, 2])


def bumpy_sphere(subdivisions=6):
    ico = trimesh.creation.icosphere(subdivisions=subdivisions)
    u = np.asarray(ico.vertices)
    return trimesh.Trimesh(u * radius(u)[:, None], ico.faces, process=False)


def unit(v):
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def distances_to_surface(low, n=200_000, seed=0):
    """Upper bounds of the distances low -> analytic surface and analytic surface -> low.

    A point p of the low is within | |p| - r(p / |p|) | of the surface (that radial point is on it);
    a surface point r(u) u is within |t - r(u)| of the low, t where the ray along -u from 2u meets it.
    """
    rng = np.random.default_rng(seed)
    p, _ = trimesh.sample.sample_surface(low, n, seed=seed)
    to_surface = np.abs(np.linalg.norm(p, axis=1) - radius(unit(p)))
    u = unit(rng.normal(size=(n, 3)))
    hits = HighScene.from_mesh(low).intersect(2 * u, -u, np.full(n, 2.0), keep_backfaces=True)
    assert (hits.face >= 0).all()
    to_low = np.abs((2.0 - hits.t) - radius(u))
    return to_surface, to_low


@pytest.fixture(scope="module")
def high():
    return bumpy_sphere(6)  # 81,920 triangles


def test_fidelity_and_topology_on_the_bumpy_sphere(high):
    low = meshbake.decimate(high, faces=5000)
    assert abs(len(low.faces) - 5000) <= 50
    diagonal = np.linalg.norm(np.ptp(high.vertices, axis=0))
    a, b = distances_to_surface(low)
    hausdorff, mean = max(a.max(), b.max()), np.concatenate([a, b]).mean()
    assert hausdorff <= 0.005 * diagonal, hausdorff / diagonal
    assert mean <= 0.001 * diagonal, mean / diagonal
    check = trimesh.Trimesh(low.vertices, low.faces, process=False)  # an independent opinion
    assert check.is_watertight and check.is_winding_consistent and check.euler_number == 2
    assert check.volume > 0  # outward, as the input
    t = describe(low.faces)
    assert t.closed_manifold and t.genus == 0 and t.components == 1
    assert not hasattr(low.visual, "uv") or low.visual.uv is None
    # Smooth normals: close to the analytic sphere's radial direction, never a facet's.
    cos = np.einsum("ij,ij->i", low.vertex_normals, unit(low.vertices))
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 12
    assert low.metadata["decimate"]["faces_in"] == len(high.faces)


def test_ratio_and_seams_are_welded(high):
    with_seams = meshbake.unwrap(meshbake.load_mesh(trimesh.creation.icosphere(4)))  # split along UV seams
    assert len(with_seams.vertices) > 2562 and not describe(with_seams.faces).closed_manifold
    v, f = decimate_module.weld(with_seams.vertices, with_seams.faces)
    assert len(v) == 2562 and np.array_equal(v[f], with_seams.vertices[with_seams.faces])  # same triangles
    _, first = np.unique(with_seams.vertices, axis=0, return_index=True)
    assert np.array_equal(v, with_seams.vertices[np.sort(first)])  # first occurrences, in the input's order
    v, f = decimate_module.weld(high.vertices, high.faces)
    assert np.array_equal(v, high.vertices) and np.array_equal(f, high.faces)  # welded already: unchanged
    low = meshbake.decimate(with_seams, ratio=0.25)
    assert len(low.faces) == pytest.approx(0.25 * 5120, abs=20)
    assert describe(low.faces).closed_manifold and getattr(low.visual, "uv", None) is None


@pytest.mark.parametrize("shape, genus, components", [("torus", 1, 1), ("two_spheres", 0, 2)])
def test_closed_manifolds_keep_their_genus(shape, genus, components):
    if shape == "torus":
        mesh = trimesh.creation.torus(1.0, 0.3, major_sections=120, minor_sections=60)
    else:
        a = trimesh.creation.icosphere(4)
        mesh = trimesh.util.concatenate([a, a.copy().apply_translation([3, 0, 0])])
    mesh.merge_vertices()
    assert describe(mesh.faces).genus == genus
    low = meshbake.decimate(mesh, faces=400 * components)
    t = describe(low.faces)
    assert t.closed_manifold and t.genus == genus and t.components == components
    check = trimesh.Trimesh(low.vertices, low.faces, process=False)
    assert check.is_watertight and check.euler_number == 2 * components - 2 * genus


def test_keep_boundary_keeps_the_border_where_it_is():
    plate = heightfield_mesh(80)  # open: one border loop, the unit square's outline
    border = lambda m: {tuple(np.round(v, 12)) for v in m.vertices[np.unique(  # noqa: E731
        m.edges_sorted[trimesh.grouping.group_rows(m.edges_sorted, require_count=1)])]}
    low = meshbake.decimate(plate, faces=600, keep_boundary=True)
    t = describe(low.faces)
    assert t.manifold and t.boundary_loops == 1 and t.genus == 0
    assert border(low) == border(plate)  # every border vertex kept, none moved
    loose = meshbake.decimate(plate, faces=600)
    assert len(border(loose)) < len(border(plate))


def test_keep_topology_on_an_open_mesh():
    plate = heightfield_mesh(60)
    low = meshbake.decimate(plate, faces=300, keep_topology=True)
    assert describe(low.faces).signature == describe(plate.faces).signature


def test_meshlab_decimator(high):
    pytest.importorskip("pymeshlab")
    low = meshbake.decimate(bumpy_sphere(5), faces=2000, decimator="meshlab", keep_topology=True)
    assert abs(len(low.faces) - 2000) <= 20 and describe(low.faces).closed_manifold
    a, b = distances_to_surface(low, n=50_000)
    assert max(a.max(), b.max()) <= 0.005 * 2 * np.sqrt(3) * (1 + AMP)


def test_topology_description_on_known_shapes():
    s = trimesh.creation.icosphere(1)
    n = len(s.vertices)
    two = np.vstack([s.faces, s.faces + n])
    assert describe(two).components == 2 and describe(two).genus == 0
    pinched = np.where(two == n, 0, two)  # the second sphere's vertex 0 is the first one's
    t = describe(pinched)
    assert t.pinched_vertices == 1 and not t.manifold and t.boundary_edges == 0
    flipped = s.faces.copy()
    flipped[0] = flipped[0][::-1]
    assert describe(flipped).misoriented_edges == 3 and not describe(flipped).closed_manifold
    grid = describe(flat_grid(5).faces)
    assert (grid.boundary_loops, grid.boundary_edges, grid.genus, grid.euler) == (1, 16, 0, 1)
    fin = np.vstack([s.faces, [[s.faces[0, 0], s.faces[0, 1], n]]])  # a third face on one edge
    assert describe(fin).nonmanifold_edges == 1
    dirty = np.array([[0, 1, 2], [2, 1, 0], [1, 1, 3], [1, 2, 3], [3, 2, 1], [0, 2, 3]])
    assert clean_faces(dirty).tolist() == [[0, 1, 2], [1, 2, 3], [0, 2, 3]]


def test_a_broken_result_is_retried_then_refused(monkeypatch):
    high = bumpy_sphere(4)  # 5,120 triangles: three decimations of the 81,920 are slow and prove no more
    calls = []
    real = decimate_module._fast

    def tearing(vertices, faces, target, keep_boundary, keep_topology, agg):
        v, f = real(vertices, faces, target, keep_boundary, keep_topology, agg)
        calls.append(agg)
        return v, f[1:] if len(calls) < 2 else f  # the first try loses a face: a hole

    monkeypatch.setattr(decimate_module, "_fast", tearing)
    low = meshbake.decimate(high, faces=1000)
    assert len(calls) == 2 and calls[1] < calls[0] and describe(low.faces).closed_manifold
    assert low.metadata["decimate"]["attempts"] == 2
    monkeypatch.setattr(decimate_module, "_fast", lambda *a: (lambda v, f: (v, f[1:]))(*real(*a)))
    with pytest.raises(MeshbakeError, match="changed the topology"):
        meshbake.decimate(high, faces=1000)


@pytest.mark.parametrize("kwargs, match", [
    (dict(faces=3), ">= 4"), (dict(faces=10**6), "has 81,920"), (dict(ratio=0.0), "between 0 and 1"),
    (dict(ratio=1.0), "between 0 and 1"), (dict(ratio=float("nan")), "finite"), (dict(ratio="0.5"), "a number"),
    (dict(faces=4.5), "whole number"), (dict(faces=True), "whole number"), (dict(faces=9, keep_topology="y"), "True"),
    (dict(ratio=1e-5), "at least 4"), (dict(), "exactly one"), (dict(faces=10, ratio=0.5), "exactly one"),
    (dict(faces=10, decimator="qem"), "decimator must be")])
def test_bad_options(high, kwargs, match):
    with pytest.raises(UsageError, match=match):
        meshbake.decimate(high, **kwargs)


def test_not_a_mesh():
    with pytest.raises(UsageError, match="mesh must be a file path or a trimesh mesh"):
        meshbake.decimate(42, faces=4)


def test_no_faces():
    with pytest.raises(InputError, match="no faces"):
        meshbake.decimate(trimesh.Trimesh(np.eye(3), np.zeros((0, 3), dtype=int), process=False), faces=4)


# ---------------------------------------------------------------------------------------------- command line


@pytest.fixture(scope="module")
def files(tmp_path_factory, high):
    d = tmp_path_factory.mktemp("dec")
    high.export(d / "rock_high.ply")
    (d / "points.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    return d


@pytest.mark.parametrize("ext", [".obj", ".ply", ".glb"])
def test_cli_decimate_writes_each_format(files, tmp_path, ext, capsys):
    out = tmp_path / f"rock_low{ext}"
    assert main(["decimate", str(files / "rock_high.ply"), "-o", str(out), "--faces", "3000"]) == 0
    back = meshbake.load_mesh(out)
    welded = decimate_module.weld(back.vertices, back.faces)[1]
    assert abs(len(back.faces) - 3000) <= 30 and describe(welded).closed_manifold
    assert "81,920 -> " in capsys.readouterr().err
    if ext == ".glb":
        from gltf_validator import ValidatorUnavailable, format_messages, validate

        try:
            issues = validate(out)
        except ValidatorUnavailable as exc:
            pytest.skip(str(exc))
        assert issues["numErrors"] == 0, format_messages(issues)


@pytest.mark.parametrize("args, code, match", [
    (["--faces", "3"], 2, ">= 4"), (["--faces", "100000"], 2, "has 81,920"), (["--ratio", "1.5"], 2, "between"),
    (["--ratio", "0"], 2, "between"), ([], 2, "one of the arguments --faces --ratio is required"),
    (["--faces", "10", "--ratio", "0.5"], 2, "not allowed with"), (["--faces", "10", "-o", "x.stl"], 2, "format")])
def test_cli_decimate_bad_options(files, tmp_path, args, code, match, capsys):
    out = tmp_path / "low.obj"
    argv = ["decimate", str(files / "rock_high.ply"), "-o", str(out), *args]
    assert main(argv) == code
    err = capsys.readouterr().err.strip()
    assert match in err and len(err.splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_cli_decimate_refuses_its_own_input_and_faceless_meshes(files, tmp_path, capsys):
    assert main(["decimate", str(files / "rock_high.ply"), "-o", str(files / "rock_high.ply"), "--faces", "9"]) == 2
    assert "would overwrite the input" in capsys.readouterr().err
    assert main(["decimate", str(files / "points.obj"), "-o", str(tmp_path / "p.obj"), "--faces", "9"]) == 1
    err = capsys.readouterr().err
    assert "points.obj" in err and ("no faces" in err or "no triangle" in err) and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_cli_meshlab_without_the_extra(files, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "pymeshlab", None)  # import pymeshlab -> ImportError
    argv = ["decimate", str(files / "rock_high.ply"), "-o", str(tmp_path / "l.obj"), "--faces", "900",
            "--decimator", "meshlab"]
    assert main(argv) == 1
    err = capsys.readouterr().err.strip()
    assert 'pip install "meshbake[meshlab]"' in err and len(err.splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_bake_decimate_writes_the_low_beside_the_maps(files, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["bake", str(files / "rock_high.ply"), "-o", str(out), "--decimate", "2000", "--size", "64"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == ["rock.glb", "rock_low.obj", "rock_normal.png", "rock_normal_object.png", "rock_report.json"]
    report = json.loads((out / "rock_report.json").read_text())
    assert report["hit_fraction"] >= 0.999 and report["low"]["decimated"]["faces_in"] == 81920
    low = meshbake.load_mesh(out / "rock_low.obj")
    assert abs(len(low.faces) - 2000) <= 20 and low.visual.uv is not None and len(low.visual.uv) == len(low.vertices)
    assert report["low"]["faces"] == len(low.faces) and report["low"]["file"] == "rock_low.obj"
    # The written low is the one the maps were baked on: baking onto it again gives the same map.
    again = tmp_path / "again"
    assert main(["bake", str(files / "rock_high.ply"), str(out / "rock_low.obj"), "-o", str(again),
                 "--size", "64"]) == 0
    from meshbake.io.png_read import read_png

    a, b = read_png(out / "rock_normal.png")[0], read_png(again / "rock_normal.png")[0]
    assert np.mean(np.abs(np.asarray(a, float) - np.asarray(b, float)) > 2) < 0.01


@pytest.mark.parametrize("extra, match", [
    ([], "give LOW or --decimate"), (["LOW", "--decimate", "900"], "give LOW or --decimate"),
    (["--decimate", "10000000"], "has 81,920"), (["--decimate", "3"], ">= 4"),
    (["--decimate", "900", "--unwrap", "never"], "unwrap")])
def test_bake_decimate_bad_options(files, tmp_path, extra, match, capsys):
    high, out = str(files / "rock_high.ply"), tmp_path / "out"
    low = [high] if "LOW" in extra else []
    argv = ["bake", high, *low, "-o", str(out), "--size", "64", *[a for a in extra if a != "LOW"]]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert match in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_library_bake_decimate(high):
    with pytest.raises(UsageError, match="not both or neither"):
        meshbake.bake(high, None, size=32)
    with pytest.raises(UsageError, match="cage"):
        meshbake.bake(high, None, decimate=500, cage=high, size=32)
    result = meshbake.bake(high, None, decimate=1500, size=64)
    assert len(result.low.faces) == result.report["low"]["decimated"]["faces_out"]
    assert abs(len(result.low.faces) - 1500) <= 15 and result.report["timings_s"]["decimate"] > 0
    assert result.report["hit_fraction"] >= 0.999


def test_batch_auto_low(files, tmp_path, batch_in_process):  # the decimation is judged, not the pool
    assets = tmp_path / "assets"
    (assets / "props").mkdir(parents=True)
    (assets / "props" / "rock_high.ply").write_bytes((files / "rock_high.ply").read_bytes())
    plan = meshbake.batch.plan(assets, tmp_path / "out", options={"size": 64})
    assert [p["status"] for p in plan.problems] == ["unpaired"] and "auto_low" in plan.problems[0]["reason"]
    (assets / "meshbake.toml").write_text("auto_low = 1200\n")
    plan = meshbake.batch.plan(assets, tmp_path / "out", options={"size": 64})
    assert not plan.problems and plan[0].low is None and plan[0].settings["decimate"] == 1200
    rep = meshbake.batch.run(plan, workers=1)
    assert rep["counts"]["baked"] == 1, rep["assets"]
    assert (tmp_path / "out" / "props" / "rock_low.obj").is_file()
    assert len(meshbake.load_mesh(tmp_path / "out" / "props" / "rock_low.obj").faces) == pytest.approx(1200, abs=12)
    (assets / "meshbake.toml").write_text("auto_low = 3\n")
    with pytest.raises(UsageError, match="auto_low"):
        meshbake.batch.plan(assets, tmp_path / "out")
