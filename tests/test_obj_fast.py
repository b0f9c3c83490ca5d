"""The fast OBJ reader against trimesh's reader, against hand-made ground truth, and on bad files."""

from pathlib import Path

import numpy as np
import pytest
import trimesh

import meshbake
from meshbake.core.errors import InputError
from meshbake.io.obj import read_obj
from meshbake.io.obj_numbers import Digits, parse_floats
from meshbake.io.parts import face_labels

DATA = Path(__file__).resolve().parent.parent / "data"


def triangle_rows(vertices, faces, *attributes):
    """Each triangle as one row (its corners' positions and attributes), rotated to start at its
    smallest corner and sorted: the mesh as a set of triangles, whatever the vertex order."""
    f = np.asarray(faces)
    per_corner = np.concatenate([np.asarray(a)[f] for a in (vertices, *attributes) if a is not None], axis=2)
    rows = []
    for shift in range(3):  # the rotation that puts the lexicographically smallest corner first
        rows.append(np.roll(per_corner, -shift, axis=1).reshape(len(f), -1))
    rows = np.stack(rows)
    best = np.zeros(len(f), dtype=int)
    for s in (1, 2):
        a, b = rows[s], rows[best, np.arange(len(f))]
        diff = a != b
        first = np.argmax(diff, axis=1)
        less = diff.any(axis=1) & (a[np.arange(len(f)), first] < b[np.arange(len(f)), first])
        best[less] = s
    out = rows[best, np.arange(len(f))]
    return out[np.lexsort(out.T[::-1])]


def trimesh_rows(path):
    m = trimesh.load(str(path), process=False)
    geoms = list(m.geometry.values()) if isinstance(m, trimesh.Scene) else [m]
    rows = []
    for g in geoms:
        uv = getattr(g.visual, "uv", None)
        normals = g._cache.cache.get("vertex_normals")
        rows.append(triangle_rows(g.vertices, g.faces, uv, normals))
    out = np.concatenate(rows)
    return out[np.lexsort(out.T[::-1])]


def fast_rows(path):
    d = read_obj(path)
    return triangle_rows(d.vertices, d.faces, d.uv, d.normals), d


def write(tmp_path, text, name="m.obj"):
    path = tmp_path / name
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    return path


def seam_cube_obj(rng):
    """A cube of quads, each face with its own UVs and normal (v/vt/vn): seams and hard edges everywhere."""
    v = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) + rng.random((8, 3)) * 1e-3
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in v.tolist()]
    lines += [f"vt {u!r} {w!r}" for u, w in rng.random((24, 2)).tolist()]
    lines += [f"vn {a:.9f} {b:.9f} {c:.9f}" for a, b, c in rng.normal(size=(6, 3))]
    for i, q in enumerate(quads):
        lines.append("f " + " ".join(f"{a + 1}/{4 * i + k + 1}/{i + 1}" for k, a in enumerate(q)))
    return "\n".join(lines) + "\n"


def test_spot_matches_trimesh():
    rows, d = fast_rows(DATA / "spot_low.obj")
    assert d.uv is not None and len(rows) == 5856
    np.testing.assert_array_equal(rows, trimesh_rows(DATA / "spot_low.obj"))


def test_seams_and_quads_match_trimesh(tmp_path):
    path = write(tmp_path, seam_cube_obj(np.random.default_rng(1)))
    rows, d = fast_rows(path)
    assert len(d.faces) == 12 and len(d.vertices) == 24  # every corner its own vertex
    np.testing.assert_array_equal(rows, trimesh_rows(path))


def test_ngons_fan_and_negative_indices_match_trimesh(tmp_path):
    rng = np.random.default_rng(2)
    angles, heights = np.linspace(0, 6, 7).tolist(), rng.random(7).tolist()
    ring = [f"v {float(np.cos(a))!r} {float(np.sin(a))!r} {z!r}" for a, z in zip(angles, heights)]
    text = "\n".join(ring + [f"vn 0 0 {k + 1}" for k in range(7)]) + "\n"
    text += "f -7//1 -6//2 -5//3 -4//4 -3//5 -2//6 -1//7\nf 1//1 2//2 3//3 4//4 5//5\nf 1//7 3//6 5//5\n"
    path = write(tmp_path, text)
    rows, d = fast_rows(path)
    assert len(d.faces) == 5 + 3 + 1
    np.testing.assert_array_equal(rows, trimesh_rows(path))


def test_negative_indices_count_from_the_face(tmp_path):
    # Two objects, each written with relative indices: -3 means the third v line before this face.
    text = "o a\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\no b\nv 5 0 0\nv 6 0 0\nv 5 1 0\nf -3 -2 -1\n"
    d = read_obj(write(tmp_path, text))
    tris = d.vertices[d.faces]
    np.testing.assert_array_equal(tris[1], [[5, 0, 0], [6, 0, 0], [5, 1, 0]])
    np.testing.assert_array_equal(tris[0], [[0, 0, 0], [1, 0, 0], [0, 1, 0]])


def test_seam_positions_split_per_corner_triple(tmp_path):
    # One position used with two UVs: two vertices; a position used with one UV stays one.
    text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nvt 0.5 0.5\n" \
           "f 1/1 2/2 3/3\nf 2/2 4/4 3/4\n"
    d = read_obj(write(tmp_path, text))
    assert len(d.vertices) == 5
    np.testing.assert_array_equal(d.uv[d.faces[0]], [[0, 0], [1, 0], [0, 1]])
    np.testing.assert_array_equal(d.uv[d.faces[1]], [[1, 0], [0.5, 0.5], [0.5, 0.5]])
    np.testing.assert_array_equal(d.vertices[d.faces[1]], [[1, 0, 0], [1, 1, 0], [0, 1, 0]])


def test_groups_objects_and_materials_per_triangle(tmp_path):
    text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\no body\ng left arm\nusemtl skin\n" \
           "f 1 2 3 4\nusemtl cloth\nf 2 4 3\ng right\nf 1 2 3\n"
    d = read_obj(write(tmp_path, text))
    labels, names = face_labels(d.runs, "material", len(d.faces))
    assert [names[i] if i >= 0 else None for i in labels] == [None, "skin", "skin", "cloth", "cloth"]
    labels, names = face_labels(d.runs, "group", len(d.faces))
    assert [names[i] if i >= 0 else None for i in labels] == [None, "left arm", "left arm", "left arm", "right"]
    labels, names = face_labels(d.runs, "object", len(d.faces))
    assert names == ["body"] and labels.tolist() == [-1, 0, 0, 0, 0]
    mesh = meshbake.load_mesh(write(tmp_path, text))
    assert "material" in mesh.metadata["obj_runs"]


def test_messy_but_valid_text_matches_trimesh(tmp_path):
    # CRLF, comments, exponents, a leading '+', UVW texture coordinates, vertex colours.
    text = ("# comment\r\nmtllib none.mtl\r\nv 1e-3 +2.5 -0.0 0.5 0.5 0.5\r\nv 1.25E+1 0 .5 1 0 0\r\n"
            "v 3 4 5. 0 1 0\r\nvt 0.25 0.75 0\r\nvt 1 1 0\r\nvt 0 1 0\r\ns 1\r\nf 1/1 2/2 3/3\r\n")
    path = write(tmp_path, text)
    rows, d = fast_rows(path)
    np.testing.assert_array_equal(rows, trimesh_rows(path))
    assert np.signbit(d.vertices[d.faces[0, 0], 2])  # -0.0 kept


def test_tabs_separate_like_spaces(tmp_path):
    # (trimesh misses a v line whose keyword is followed by a tab)
    d = read_obj(write(tmp_path, "v\t1 2 3\nv 4\t5 6\nv 7 8 9\nf\t1 2\t3\n"))
    np.testing.assert_array_equal(d.vertices[d.faces[0]], [[1, 2, 3], [4, 5, 6], [7, 8, 9]])


def test_parse_floats_is_bit_identical_to_strtod():
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.normal(size=3000) * 10.0 ** rng.integers(-8, 3, 3000), [0.0, -0.0, 1.0, -1.0]])
    # up to 15 digits in all: the plain form parse_floats handles itself
    tokens = [f"{v:.6f}" for v in x] + [f"{v:.{k}f}" for v, k in zip(x, rng.integers(0, 12, len(x)))]
    tokens += ["+1.5", ".5", "-.25", "5.", "123456789012345", "0.00000000000001", "-0"]
    text = np.frombuffer((" " + "\n".join(tokens) + "\n").encode(), dtype=np.uint8)
    got = parse_floats(text)
    want = np.fromstring(text.tobytes(), sep=" ")
    np.testing.assert_array_equal(got.view(np.uint64), want.view(np.uint64))


@pytest.mark.parametrize("token", ["1e5", "nan", "1.2.3", "1234567890123456", "-", "1-2"])
def test_parse_floats_leaves_other_forms_to_numpy(token):
    assert parse_floats(np.frombuffer(f" 1.5 {token}\n".encode(), dtype=np.uint8)) is None


def test_digits_exact_up_to_16_digits():
    rng = np.random.default_rng(4)
    values = [int(v) for v in rng.integers(0, 10 ** 16, 500)] + [0, 7, 10 ** 8, 10 ** 16 - 1, 12345678, 123456789]
    text = ("/".join(str(v) for v in values) + "\n").encode()
    ends = np.array([i for i, c in enumerate(text) if c in b"/\n"])
    lengths = np.array([len(str(v)) for v in values])
    got = Digits(np.frombuffer(text, dtype=np.uint8)).value(ends, lengths)
    assert got.tolist() == values


def test_blocks_join_across_boundaries(tmp_path, monkeypatch):
    import meshbake.io.obj_lines as obj_lines

    path = write(tmp_path, seam_cube_obj(np.random.default_rng(5)))
    whole, _ = fast_rows(path)
    monkeypatch.setattr(obj_lines, "BLOCK", 37)  # lines cut mid-number by the block size
    rows, _ = fast_rows(path)
    np.testing.assert_array_equal(rows, whole)


@pytest.mark.parametrize("text, words", [
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "face refers to v 4 but the file has 3 v lines"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -4 -2 -1\n", "face refers to v 0 but the file has 3 v lines"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "face index 0"),
    ("v 0 0 0\nv 1 x 0\nv 0 1 0\nf 1 2 3\n", "malformed number"),
    ("v 0 0 0\nv 1 0\nv 0 1 0\nf 1 2 3\n", "expected 3 numbers (line 2)"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3.5\n", "unexpected character on a face line (line 4)"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1///2 2 3\n", "malformed face corner"),
    # a corner without its vertex index (found by benchmarks/fuzz_loaders.py: it raised an IndexError)
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf /2 1 2\n", "malformed face corner (no vertex index before '/') (line 4)"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1 2 3\nf //3 1 2\n", "no vertex index before '/') (line 6)"),
    ("v 0 0 0\nf /2\n", "malformed face corner"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3/\n", "stray '/'"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\n", "mesh has no faces"),
])
def test_bad_files_one_line_error_naming_the_file(tmp_path, text, words):
    path = write(tmp_path, text, "bad_high.obj")
    with pytest.raises(InputError) as exc:
        meshbake.load_mesh(path)
    message = str(exc.value)
    assert "bad_high.obj" in message and words in message and "\n" not in message


@pytest.mark.parametrize("short", ["f 1/1", "f 1//1", "f 2/1/1 3/1/1"])
def test_indices_only_on_faces_too_short_to_make_a_triangle(tmp_path, short):
    """A vt / vn index only on a face of fewer than 3 corners (skipped): no corner of a triangle has one, so the
    mesh has no UVs / normals from the file (this raised a ValueError: found by benchmarks/fuzz_loaders.py)."""
    path = write(tmp_path, f"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n{short}\nf 1 2 3\n")
    d = read_obj(path)
    np.testing.assert_array_equal(d.faces, [[0, 1, 2]])
    assert d.uv is None and d.normals is None
    assert len(meshbake.load_mesh(path).faces) == 1


def test_more_normals_than_positions_with_matching_indices(tmp_path):
    text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nvn 0 1 0\nvn 1 0 0\nvn 9 9 9\nf 1//1 2//2 3//3\n"
    path = write(tmp_path, text)
    rows, d = fast_rows(path)
    assert len(d.normals) == len(d.vertices) == 3
    np.testing.assert_array_equal(rows, trimesh_rows(path))


def test_progress_counts_every_byte_and_bar_only_for_big_files(tmp_path, monkeypatch, capsys):
    import meshbake.io.obj as obj_fast
    import meshbake.io.obj_lines as obj_lines

    path = write(tmp_path, seam_cube_obj(np.random.default_rng(6)))
    seen = []
    monkeypatch.setattr(obj_lines, "BLOCK", 100)
    read_obj(path, progress=seen.append)
    assert sum(seen) == path.stat().st_size and len(seen) > 1
    assert obj_fast._progress_bar(path, True) is None  # small file: no bar
    meshbake.load_mesh(path, progress=True)
    assert "reading" not in capsys.readouterr().err
    monkeypatch.setattr(obj_fast, "BAR_BYTES", 10)
    assert obj_fast._progress_bar(path, False) is None and obj_fast._progress_bar(path, None) is None  # no tty
    meshbake.load_mesh(path, progress=True)
    assert "reading m.obj" in capsys.readouterr().err


# ------------------------------------------------- OBJ features other tools write (issue 17)
def with_comments(text):
    """``text`` with a comment after every element line, and one with a '#' glued to the last number."""
    lines = text.splitlines()
    out = [f"{line} # {k} note, f 9 9 9 /" if k % 2 else f"{line}#tight" for k, line in enumerate(lines)]
    return "# exported by a tool\n" + "\n".join(out) + "\n"


def with_continuations(text, crlf=False):
    """``text`` with every face line broken after its first corner by a trailing backslash."""
    nl = "\r\n" if crlf else "\n"
    out = []
    for line in text.splitlines():
        if line.startswith("f "):
            head, first, rest = line.split(" ", 2)
            line = f"{head} {first} \\{nl}   {rest}"
        out.append(line)
    return nl.join(out) + nl


@pytest.mark.parametrize("block", [1 << 20, 37])
def test_comments_after_elements_read_as_the_file_without_them(tmp_path, monkeypatch, block):
    import meshbake.io.obj_lines as obj_lines

    clean = write(tmp_path, seam_cube_obj(np.random.default_rng(7)), "clean.obj")
    commented = write(tmp_path, with_comments(clean.read_text()), "commented.obj")
    monkeypatch.setattr(obj_lines, "BLOCK", block)  # a comment cut by a block boundary too
    rows, d = fast_rows(commented)
    assert d.uv is not None and d.normals is not None
    np.testing.assert_array_equal(rows, trimesh_rows(clean))


@pytest.mark.parametrize("block, crlf", [(1 << 20, False), (1 << 20, True), (41, False)])
def test_backslash_continued_lines_read_as_one(tmp_path, monkeypatch, block, crlf):
    import meshbake.io.obj_lines as obj_lines

    clean = write(tmp_path, seam_cube_obj(np.random.default_rng(8)), "clean.obj")
    continued = write(tmp_path, with_continuations(clean.read_text(), crlf), "continued.obj")
    assert continued.read_bytes().count(b"\\") == 6
    monkeypatch.setattr(obj_lines, "BLOCK", block)  # a continuation across a block boundary too
    rows, _ = fast_rows(continued)
    np.testing.assert_array_equal(rows, trimesh_rows(clean))


def test_line_numbers_survive_continuations_and_comments(tmp_path):
    text = "v 0 0 0 # a\nv 1 0 0\nv 0 1 0\nf 1 \\\n 2 \\\n 3\nf 1 2 3.5\n"
    path = write(tmp_path, text, "bad.obj")
    with pytest.raises(InputError, match=r"bad\.obj: unexpected character on a face line \(line 7\)"):
        read_obj(path)


PLATE_AND_LABEL = """o plate
v 0 0 0
v 2 0 0
v 2 1 0
v 0 1 0
vt 0.1 0.2
vt 0.9 0.2
vt 0.9 0.7
vt 0.1 0.7
vn 0 0 1
f 1/1/1 2/2/1 3/3/1 4/4/1
o label
v 0 0 0.5
v 0 1 0.5
v 0 0 1.5
f 5 6 7
"""


@pytest.mark.parametrize("block", [1 << 20, 64])
def test_parts_with_and_without_vt_vn_keep_what_each_has(tmp_path, monkeypatch, block):
    import meshbake.io.obj_lines as obj_lines

    path = write(tmp_path, PLATE_AND_LABEL, "merged.obj")
    monkeypatch.setattr(obj_lines, "BLOCK", block)  # with 64, the label's block has no vt or vn at all
    d = read_obj(path)
    # trimesh reads the positions (it drops UVs and normals of such a file): the triangles agree.
    np.testing.assert_array_equal(triangle_rows(d.vertices, d.faces), trimesh_rows(path)[:, :9])
    plate = d.vertices[d.faces][:, :, 2].max(axis=1) < 0.25  # z = 0: the plate's two triangles
    assert plate.sum() == 2 and d.uv_missing.tolist() == (~plate).tolist()
    uv_of = {(0, 0): (0.1, 0.2), (2, 0): (0.9, 0.2), (2, 1): (0.9, 0.7), (0, 1): (0.1, 0.7)}
    for f in d.faces[plate]:
        for v in f:
            assert tuple(d.uv[v]) == uv_of[tuple(d.vertices[v][:2].astype(int))]
            assert d.normals[v].tolist() == [0, 0, 1]
    label = meshbake.load_mesh(path)  # corners without vn: the smooth normal there (the label's plane, x)
    lv = label.faces[~plate].reshape(-1)
    np.testing.assert_allclose(np.abs(label.vertex_normals[lv]), [[1, 0, 0]] * 3, atol=1e-12)
    np.testing.assert_array_equal(label.vertex_normals[label.faces[plate].reshape(-1)], [[0, 0, 1]] * 6)


def test_a_low_with_a_part_without_uvs_names_it(tmp_path):
    from meshbake.core.errors import InputError as IE

    low = write(tmp_path, PLATE_AND_LABEL, "merged_low.obj")
    high = write(tmp_path, PLATE_AND_LABEL.replace("vt", "#").replace("/1/1", "").replace("/2/1", "")
                 .replace("/3/1", "").replace("/4/1", ""), "merged_high.obj")
    with pytest.raises(IE, match=r"merged_low\.obj: 1 faces have no UVs \(part 'label'\).*--unwrap always"):
        meshbake.bake(high, low, size=16, samples=1, maps=("normal",), unwrap="auto")
    result = meshbake.bake(high, low, size=16, samples=1, maps=("normal",), unwrap="always")
    assert result.report["coverage"] > 0


def test_a_file_without_comments_or_continuations_takes_the_fast_path(tmp_path, monkeypatch):
    import meshbake.io.obj as obj

    cleaned = []
    real = obj.clean_lines
    monkeypatch.setattr(obj, "clean_lines", lambda buf: cleaned.append(len(buf)) or real(buf))
    read_obj(write(tmp_path, seam_cube_obj(np.random.default_rng(9)), "plain.obj"))
    assert cleaned == []
    read_obj(write(tmp_path, with_comments(seam_cube_obj(np.random.default_rng(9))), "commented.obj"))
    assert len(cleaned) == 1
