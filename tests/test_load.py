"""Loading keeps authored UVs and normals exactly, and merges scenes with a warning."""

from pathlib import Path

import numpy as np
import pytest
import trimesh
from analytic import flat_grid, unit

import meshbake
from meshbake.io.gltf import write_glb

DATA = Path(__file__).resolve().parent.parent / "data"


def parse_obj(path):
    """A minimal independent OBJ reader: per face corner position, uv and normal."""
    v, vt, vn, corners = [], [], [], []
    for line in Path(path).read_text().splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "v":
            v.append([float(x) for x in parts[1:4]])
        elif parts[0] == "vt":
            vt.append([float(x) for x in parts[1:3]])
        elif parts[0] == "vn":
            vn.append([float(x) for x in parts[1:4]])
        elif parts[0] == "f":
            idx = [[int(i) - 1 if i else -1 for i in (c.split("/") + ["", ""])[:3]] for c in parts[1:]]
            for k in range(1, len(idx) - 1):  # fan triangulation
                corners.append([idx[0], idx[k], idx[k + 1]])
    return np.array(v), np.array(vt) if vt else None, np.array(vn) if vn else None, np.array(corners)


def test_obj_uv_seams_survive_exactly():
    v, vt, _, corners = parse_obj(DATA / "spot_low.obj")
    mesh = meshbake.load_mesh(DATA / "spot_low.obj")
    assert len(mesh.faces) == len(corners)
    got_p = mesh.vertices[mesh.faces]
    got_uv = mesh.visual.uv[mesh.faces]
    assert np.allclose(got_p, v[corners[..., 0]], atol=1e-9)
    assert np.allclose(got_uv, vt[corners[..., 1]], atol=1e-9)


def test_obj_authored_normals_are_kept(tmp_path):
    # Deliberately non-smooth normals: any recomputation would be visible.
    low = flat_grid(4, normals=unit(np.random.default_rng(2).normal(size=(16, 3)) + [0, 0, 3]))
    low.export(tmp_path / "odd.obj")
    _, _, vn, corners = parse_obj(tmp_path / "odd.obj")
    mesh = meshbake.load_mesh(tmp_path / "odd.obj")
    assert mesh.metadata["normals_authored"]
    assert np.allclose(mesh.vertex_normals[mesh.faces], unit(vn[corners[..., 2]]), atol=1e-6)


@pytest.mark.parametrize("ext", ["stl", "off", "ply"])
def test_missing_normals_become_smooth_area_weighted(tmp_path, ext):
    sphere = trimesh.creation.icosphere(subdivisions=3)
    path = tmp_path / f"ball.{ext}"
    sphere.export(path)  # STL: a triangle soup with facet normals only; OFF and PLY: no normals
    mesh = meshbake.load_mesh(path)
    if ext == "stl":
        assert not mesh.metadata["normals_authored"]
    # Smooth normals of a fine sphere point radially, even across the STL's split vertices.
    cos = np.sum(mesh.vertex_normals * unit(mesh.vertices), axis=1)
    assert cos.min() > np.cos(np.radians(2.0))


def test_glb_scene_is_merged_keeping_its_parts(tmp_path):
    a = flat_grid(3)
    b = flat_grid(3)
    scene = trimesh.Scene()
    scene.add_geometry(a, node_name="a")
    scene.add_geometry(b, node_name="b", transform=trimesh.transformations.translation_matrix([2, 0, 0]))
    path = tmp_path / "two.glb"
    scene.export(path)
    mesh = meshbake.load_mesh(path)
    assert len(mesh.faces) == len(a.faces) + len(b.faces)
    parts = mesh.metadata["parts"]  # the nodes, for bake groups (meshbake.baking.groups)
    assert sorted(parts["names"]) == ["a", "b"]
    b_faces = parts["labels"] == parts["names"].index("b")
    assert b_faces.sum() == len(b.faces) and mesh.vertices[mesh.faces[b_faces]][..., 0].min() >= 2.0
    assert np.isclose(mesh.vertices[:, 0].max(), 3.0)  # the node transform is applied
    assert mesh.visual.uv.shape == (len(mesh.vertices), 2)


def test_our_glb_loads_back_with_its_normals(tmp_path):
    low = flat_grid(3, normals=unit(np.tile([0.1, 0.2, 1.0], (9, 1))))
    write_glb(tmp_path / "m.glb", low.vertices, low.vertex_normals, low.visual.uv, meshbake.tangents(low), low.faces)
    mesh = meshbake.load_mesh(tmp_path / "m.glb")
    assert np.allclose(mesh.vertex_normals, low.vertex_normals, atol=1e-6)
    assert np.allclose(mesh.visual.uv, low.visual.uv, atol=1e-6)
