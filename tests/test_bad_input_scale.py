"""Bad input at scale, on small generated files: truncated OBJ and PLY, a PLY header declaring
2^31 vertices, OBJ faces past the vertex count: one-line InputError naming the file, at once."""

import time

import numpy as np
import pytest
import trimesh

import meshbake
from meshbake.core.errors import InputError


def sphere(subdivisions=3):
    return trimesh.creation.icosphere(subdivisions=subdivisions)


def obj_text(mesh):
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in mesh.vertices.tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.faces.tolist()]
    return ("\n".join(lines) + "\n").encode()


def ply_bytes(mesh, count_override=None, ascii=False):
    n = count_override if count_override is not None else len(mesh.vertices)
    header = (f"ply\nformat {'ascii' if ascii else 'binary_little_endian'} 1.0\nelement vertex {n}\n"
              "property float x\nproperty float y\nproperty float z\n"
              f"element face {len(mesh.faces)}\nproperty list uchar int vertex_indices\nend_header\n").encode()
    if ascii:
        body = "".join(f"{x} {y} {z}\n" for x, y, z in mesh.vertices.tolist())
        body += "".join(f"3 {a} {b} {c}\n" for a, b, c in mesh.faces.tolist())
        return header + body.encode()
    face = np.empty(len(mesh.faces), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    face["n"], face["i"] = 3, mesh.faces
    return header + mesh.vertices.astype("<f4").tobytes() + face.tobytes()


def error_of(path):
    t0 = time.perf_counter()
    with pytest.raises(InputError) as exc:
        meshbake.load_mesh(path)
    assert time.perf_counter() - t0 < 5
    message = str(exc.value)
    assert path.name in message and "\n" not in message
    return message


def test_obj_cut_inside_the_faces(tmp_path):
    data = obj_text(sphere())
    path = tmp_path / "cut_high.obj"
    path.write_bytes(data[: data.index(b"\nf ", int(len(data) * 0.8)) + 5])  # "f 12": mid-face
    assert "truncated" in error_of(path)


def test_obj_cut_inside_a_number_line(tmp_path):
    data = obj_text(sphere())
    path = tmp_path / "cut_high.obj"
    path.write_bytes(data[: data.index(b"\nv ", 500) + 4])  # "v -0.": one number short
    assert "truncated" in error_of(path)


def test_obj_cut_inside_the_vertices_has_no_faces(tmp_path):
    data = obj_text(sphere())
    path = tmp_path / "cut_high.obj"
    path.write_bytes(data[: data.index(b"\nv ", 500) + 1])
    assert "no faces" in error_of(path)


def test_obj_face_index_past_the_vertices(tmp_path):
    m = sphere()
    path = tmp_path / "past_high.obj"
    text = obj_text(m) + f"f 1 2 {len(m.vertices) + 7}\n".encode()
    path.write_bytes(text)
    assert f"refers to v {len(m.vertices) + 7} but the file has {len(m.vertices)} v lines" in error_of(path)


@pytest.mark.parametrize("ascii", [False, True])
def test_ply_header_declaring_2_31_vertices(tmp_path, ascii):
    path = tmp_path / "huge_high.ply"
    path.write_bytes(ply_bytes(sphere(1), count_override=2**31, ascii=ascii))
    message = error_of(path)
    assert "2,147,483,648 vertex" in message and "truncated or corrupt" in message


@pytest.mark.parametrize("keep", [0.3, 0.9])
def test_truncated_binary_ply(tmp_path, keep):
    data = ply_bytes(sphere())
    path = tmp_path / "cut_high.ply"
    path.write_bytes(data[: int(len(data) * keep)])
    error_of(path)


def test_ply_without_end_header(tmp_path):
    path = tmp_path / "head_high.ply"
    path.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 3\n")
    assert "end_header" in error_of(path)


@pytest.mark.parametrize("ascii", [False, True])
def test_valid_ply_still_loads(tmp_path, ascii):
    m = sphere(2)
    path = tmp_path / "ok.ply"
    path.write_bytes(ply_bytes(m, ascii=ascii))
    loaded = meshbake.load_mesh(path)
    assert len(loaded.faces) == len(m.faces)
    np.testing.assert_allclose(loaded.vertices, m.vertices, atol=1e-6)


def test_memory_estimate_counts_the_high_before_reading_it(tmp_path, monkeypatch):
    # A high whose file alone implies more triangles than memory can hold is refused up front,
    # from its size (the file here is sparse: nothing of it is read).
    import meshbake.core.memory
    from meshbake.baking.budget import HIGH_BYTES_PER_TRIANGLE, estimate_bytes, high_triangles
    from meshbake.baking.settings import make_settings

    path = tmp_path / "big_high.obj"
    with open(path, "wb") as fh:
        fh.truncate(4 << 30)
    assert high_triangles(path) == (4 << 30) // 60
    assert high_triangles(sphere(2)) == 320
    settings = make_settings(size=64)
    assert estimate_bytes(settings, 1000) - estimate_bytes(settings) == 1000 * HIGH_BYTES_PER_TRIANGLE
    monkeypatch.setattr(meshbake.core.memory, "available_bytes", lambda: 16 << 30)
    t0 = time.perf_counter()
    with pytest.raises(meshbake.UsageError, match="GiB"):
        meshbake.bake(path, sphere(1), size=64)
    assert time.perf_counter() - t0 < 10  # refused before reading 4 GB, which would take minutes
