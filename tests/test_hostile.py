"""Hostile assets and faults: meshbake touches only its own outputs, never hangs, always says what failed.

Every case is built here, in temporary folders. One test group per promise of the README's "Errors" section.
"""

from __future__ import annotations

import json
import os
import signal
import stat
import struct
import subprocess
import sys
import time
import zlib
from pathlib import Path

import numpy as np
import pytest
import trimesh
from analytic import flat_grid, heightfield_mesh
from helpers import REPO, assert_one_line_error, glb_bytes, run_cli

import meshbake
from meshbake import batch
from meshbake.core.errors import InputError, MeshbakeError, UsageError


@pytest.fixture(scope="module")
def plate(tmp_path_factory):
    d = tmp_path_factory.mktemp("plate")
    heightfield_mesh(30).export(d / "plate_high.ply")
    flat_grid(3).export(d / "plate_low.obj")
    return d


def _tree(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _glb(doc: dict, binary: bytes, path: Path) -> Path:
    path.write_bytes(glb_bytes(doc, binary))
    return path


_POS = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], np.float32)
_UV = np.array([[0, 0], [1, 0], [0, 1], [1, 1]], np.float32)
_IDX = np.array([0, 1, 2, 1, 3, 2], np.uint32)


def _quad_doc(**extra) -> tuple[dict, bytes]:
    """A two-triangle glTF with POSITION, TEXCOORD_0, indices and no material."""
    data = _POS.tobytes() + _UV.tobytes() + _IDX.tobytes()
    doc = {"asset": {"version": "2.0"}, "buffers": [{"byteLength": len(data)}],
           "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 48},
                           {"buffer": 0, "byteOffset": 48, "byteLength": 32},
                           {"buffer": 0, "byteOffset": 80, "byteLength": 24}],
           "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
                          "min": [0, 0, 0], "max": [1, 1, 0]},
                         {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC2"},
                         {"bufferView": 2, "componentType": 5125, "count": 6, "type": "SCALAR"}],
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2}]}],
           "nodes": [{"mesh": 0}], "scenes": [{"nodes": [0]}], "scene": 0}
    doc.update(extra)
    return doc, data


# ------------------------------------------------------------------ 1. only its own outputs, inside OUT

def test_an_output_that_is_an_input_is_refused_before_any_work(plate, tmp_path):
    from meshbake.io.export import write_mesh

    low = write_mesh(tmp_path / "rock.glb", meshbake.load_mesh(plate / "plate_low.obj"))
    before = _tree(tmp_path)
    proc = run_cli("bake", plate / "plate_high.ply", low, "-o", tmp_path, "--size", "16")
    assert_one_line_error(proc, 2, "rock.glb", "overwrite the input")
    assert _tree(tmp_path) == before  # nothing written, the input untouched
    # The high can be the victim too: rock.glb as high, rock_low.obj as low -> OUT/rock.glb.
    (tmp_path / "rock_low.obj").write_bytes((plate / "plate_low.obj").read_bytes())
    before = _tree(tmp_path)
    proc = run_cli("bake", low, tmp_path / "rock_low.obj", "-o", tmp_path, "--size", "16")
    assert_one_line_error(proc, 2, "overwrite the input")
    assert _tree(tmp_path) == before


def test_single_file_commands_refuse_to_overwrite_their_input(tmp_path):
    from meshbake.io.png import write_png

    h = write_png(tmp_path / "h.png", np.random.default_rng(0).random((8, 8)), bit_depth=16)
    before = h.read_bytes()
    assert_one_line_error(run_cli("height2normal", h, "-o", h), 2, "overwrite the input")
    assert_one_line_error(run_cli("normal2height", h, "-o", tmp_path / "." / "h.png"), 2, "overwrite the input")
    link = tmp_path / "link.png"
    link.symlink_to(h)
    assert_one_line_error(run_cli("height2normal", h, "-o", link), 2, "overwrite the input")
    assert h.read_bytes() == before


@pytest.mark.parametrize("stem", ["../evil", "/tmp/evil", "a/b", "..", "", "x\0y"])
def test_save_refuses_a_stem_that_leaves_the_folder(plate, tmp_path, stem):
    result = meshbake.bake(plate / "plate_high.ply", plate / "plate_low.obj", size=16, samples=1)
    with pytest.raises(UsageError, match="stem"):
        result.save(tmp_path / "out", stem=stem)
    assert not (tmp_path / "out").exists() and not (tmp_path / "evil_normal.png").exists()


def _asset(plate, folder: Path, name: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{name}_high.ply").write_bytes((plate / "plate_high.ply").read_bytes())
    (folder / f"{name}_low.obj").write_bytes((plate / "plate_low.obj").read_bytes())


def _batch(assets, out, **options):
    options = {"size": 16, "samples": 1, **options}
    return batch.run(batch.plan(assets, out, options=options), workers=1)


def test_state_file_outputs_outside_out_are_never_deleted(plate, tmp_path, batch_in_process):
    _asset(plate, tmp_path / "assets", "rock")
    out = tmp_path / "out"
    out.mkdir()
    victims = [tmp_path / "victim.txt", tmp_path / "assets" / "rock_low.obj"]
    victims[0].write_text("keep me")
    (out / "inner").mkdir()
    (out / "inner" / "link.txt").symlink_to(victims[0])
    listed = ["../victim.txt", str(victims[0]), "inner/../../victim.txt", "../assets/rock_low.obj",
              "inner/link.txt"]
    state = {"format": 1, "assets": {"rock": {"status": "baked", "meshbake": meshbake.__version__, "inputs": {},
                                              "settings": {}, "outputs": listed}}}
    (out / ".meshbake-batch-state.json").write_text(json.dumps(state))
    before = {v: v.read_bytes() for v in victims}
    report = _batch(tmp_path / "assets", out)
    assert report["counts"]["baked"] == 1
    assert {v: v.read_bytes() for v in victims} == before
    assert (out / "inner" / "link.txt").is_symlink()


@pytest.mark.parametrize("text", ["[]", '{"format": 1, "assets": []}', '{"format": 1, "assets": {"rock": 5}}',
                                  '{"format": 1, "assets": {"rock": {"inputs": [], "outputs": 3}}}',
                                  "\xff\xfe garbage", '{"format": 1, "assets": {"rock": {"inputs": {"low": 1}}}}'])
def test_a_state_file_of_the_wrong_shape_is_ignored_and_everything_rebakes(plate, tmp_path, batch_in_process, text):
    _asset(plate, tmp_path / "assets", "rock")
    out = tmp_path / "out"
    out.mkdir()
    (out / ".meshbake-batch-state.json").write_bytes(text.encode("latin-1"))
    report = _batch(tmp_path / "assets", out)
    assert report["counts"]["baked"] == 1 and report["counts"]["failed"] == 0
    json.loads((out / ".meshbake-batch-state.json").read_text())  # rewritten whole


def test_batch_refuses_an_asset_whose_outputs_would_overwrite_an_input(plate, tmp_path, batch_in_process):
    _asset(plate, tmp_path, "rock")
    (tmp_path / "rock.glb").write_bytes(b"not mine")  # becomes an input with --low-pattern '*'
    jobs = batch.plan(tmp_path, tmp_path, options={"size": 16}, patterns={"low": "*"})
    reasons = [p["reason"] for p in jobs.problems if p["id"] == "rock"]
    assert any("overwrite the input" in r for r in reasons), jobs.problems
    batch.run(jobs, workers=1)
    assert (tmp_path / "rock.glb").read_bytes() == b"not mine"


# ------------------------------------------------------------------ 2. never hang

def test_a_fifo_or_a_device_as_a_mesh_fails_at_once(plate, tmp_path):
    fifo = tmp_path / "rock_low.obj"
    os.mkfifo(fifo)
    proc = run_cli("bake", plate / "plate_high.ply", fifo, "-o", tmp_path / "out")
    assert_one_line_error(proc, 1, "rock_low.obj", "FIFO")
    dev = tmp_path / "zero_high.ply"
    dev.symlink_to("/dev/zero")
    assert_one_line_error(run_cli("bake", dev, plate / "plate_low.obj", "-o", tmp_path / "out"), 1,
                          "zero_high.ply", "character device")
    assert not (tmp_path / "out").exists()


def test_batch_fails_a_fifo_asset_and_bakes_the_others(plate, tmp_path, batch_in_process):
    _asset(plate, tmp_path / "assets", "good")
    (tmp_path / "assets" / "bad_high.ply").write_bytes((plate / "plate_high.ply").read_bytes())
    os.mkfifo(tmp_path / "assets" / "bad_low.obj")
    proc = run_cli("batch", tmp_path / "assets", "-o", tmp_path / "out", "--size", "16", "--samples", "1", "-q")
    assert proc.returncode == 1, proc.stderr
    report = json.loads((tmp_path / "out" / "batch_report.json").read_text())
    status = {a["id"]: (a["status"], a["reason"]) for a in report["assets"]}
    assert status["good"][0] == "baked"
    assert status["bad"][0] == "failed" and "not a regular file" in status["bad"][1]


def _gltf_with_buffer(folder: Path, uri: str) -> Path:
    doc, data = _quad_doc()
    doc["buffers"][0]["uri"] = uri
    path = folder / "quad_low.gltf"
    path.write_text(json.dumps(doc))
    return path


def test_gltf_buffer_uris_that_are_not_plain_files_fail_and_are_not_hashed(tmp_path):
    # One child process (a hang on /dev/zero would meet its timeout) tries every URI in turn.
    uris = ["/dev/zero", "zero.bin", "file:///dev/zero", "http://example.invalid/a.bin"]
    paths = []
    for k, uri in enumerate(uris):
        (tmp_path / str(k)).mkdir()
        (tmp_path / str(k) / "zero.bin").symlink_to("/dev/zero")
        paths.append(_gltf_with_buffer(tmp_path / str(k), uri))
    code = ("import sys; from pathlib import Path; from meshbake.batch.state import file_digest; "
            "from meshbake.io.gltf import read_glb; from meshbake.core.errors import InputError\n"
            "for p in sys.argv[1:]:\n"
            "    print(file_digest(Path(p)))\n"
            "    try: read_glb(p); print('read')\n"
            "    except InputError as e: print('refused', e)")  # the preview's reader follows the same rules
    proc = subprocess.run([sys.executable, "-c", code, *map(str, paths)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert len(lines) == 2 * len(uris), proc.stdout
    for uri, path, digest, read in zip(uris, paths, lines[0::2], lines[1::2]):
        assert len(digest) == 64, (uri, digest)
        assert read.startswith("refused") and "quad_low.gltf" in read, (uri, read)
        with pytest.raises(InputError, match="quad_low.gltf"):
            meshbake.load_mesh(path)


def test_obj_material_libraries_that_are_devices_do_not_hang(plate, tmp_path):
    (tmp_path / "zero.mtl").symlink_to("/dev/zero")
    obj = tmp_path / "mtl_low.obj"
    obj.write_bytes(b"mtllib /dev/zero\nmtllib zero.mtl\nmtllib ../../../../dev/zero\nusemtl a\n"
                    + (plate / "plate_low.obj").read_bytes())
    code = "import sys, meshbake; print(len(meshbake.load_mesh(sys.argv[1]).faces))"
    proc = subprocess.run([sys.executable, "-c", code, str(obj)], capture_output=True, text=True, timeout=60)
    # Material libraries are not needed to load the mesh: the devices are passed over, never read.
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    assert proc.stdout.strip() == str(len(trimesh.load(plate / "plate_low.obj", process=False).faces))


def test_a_gltf_buffer_beside_it_is_read_and_hashed(tmp_path):
    from meshbake.batch.state import file_digest

    doc, data = _quad_doc()
    (tmp_path / "quad.bin").write_bytes(data)
    path = _gltf_with_buffer(tmp_path, "quad.bin")
    mesh = meshbake.load_mesh(path)
    assert np.allclose(mesh.vertices, _POS)
    first = file_digest(path)
    (tmp_path / "quad.bin").write_bytes(data[:-1] + b"\1")  # the buffer is part of the asset's content
    assert file_digest(path) != first


def test_xatlas_gets_bounded_padding(monkeypatch):
    from meshbake.mesh import uv_unwrap

    seen = {}
    real = uv_unwrap._run_worker

    def spy(header, payload, timeout, *rest):
        seen.update(header, timeout=timeout)
        return real(header, payload, timeout, *rest)

    monkeypatch.setattr(uv_unwrap, "_run_worker", spy)
    mesh = trimesh.creation.icosphere(1)
    out = uv_unwrap.unwrap(mesh, size=(256, 256), padding=1000, timeout=60)
    assert seen["padding"] <= uv_unwrap.MAX_CHART_GAP and seen["timeout"] == 60
    assert len(out.faces) == len(mesh.faces)


def test_a_non_manifold_fan_unwraps_on_a_small_map(plate, tmp_path):
    angles = np.linspace(0, 2 * np.pi, 50, endpoint=False)
    v = np.vstack([[0, 0, 0], [0, 0, 1], np.c_[np.cos(angles), np.sin(angles), np.full(50, 0.5)]])
    fan = trimesh.Trimesh(v, [[0, 1, 2 + i] for i in range(50)], process=False)  # 50 faces on one edge
    fan.export(tmp_path / "fan_low.ply")
    # xatlas runs in unwrap's own child process under its timeout; it used to spin the whole 300 s limit.
    m = meshbake.load_mesh(tmp_path / "fan_low.ply")
    assert len(meshbake.unwrap(m, size=(64, 64), padding=16, timeout=250).faces) == 50


def test_padding_and_unwrap_timeout_are_checked_and_named(plate, tmp_path):
    high = plate / "plate_high.ply"
    sphere = tmp_path / "ball.ply"
    trimesh.creation.icosphere(2).export(sphere)
    for value in ("1000000000000000000000", "-1", "1.5"):
        proc = run_cli("bake", high, sphere, "-o", tmp_path / "out", "--padding", value)
        assert_one_line_error(proc, 2, "padding", value)
        assert "object at" not in proc.stderr
    proc = run_cli("bake", high, sphere, "-o", tmp_path / "out", "--unwrap-timeout", "0.0001")
    assert_one_line_error(proc, 1, "ball.ply", "--unwrap-timeout")
    assert_one_line_error(run_cli("bake", high, sphere, "-o", tmp_path / "out", "--unwrap-timeout", "nan"), 2,
                          "unwrap-timeout")


# ------------------------------------------------------------------ 3. one line, naming the file

def test_output_folder_problems_name_the_path_and_the_cause(plate, tmp_path):
    high, low = plate / "plate_high.ply", plate / "plate_low.obj"
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    assert_one_line_error(run_cli("bake", high, low, "-o", blocker, "--size", "16"), 2, "afile", "not a folder")
    # A file where a parent folder should be: the -o given is wrong, refused before the bake like the above.
    for out in (blocker / "sub", blocker / "sub" / "deeper"):
        assert_one_line_error(run_cli("bake", high, low, "-o", out, "--size", "16"), 2, f"{blocker} exists",
                              "not a folder")
    proc = run_cli("bake", high, low, "-o", "/proc/meshbake-test-out", "--size", "16")
    assert_one_line_error(proc, 1, "/proc/meshbake-test-out")


def test_a_full_file_system_names_the_file_and_leaves_no_part_file(plate, tmp_path, monkeypatch):
    import errno

    from meshbake.core import atomic

    result = meshbake.bake(plate / "plate_high.ply", plate / "plate_low.obj", size=16, samples=1)

    def full(*args):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(atomic.os, "replace", full)
    with pytest.raises(MeshbakeError, match=r"plate_normal\.png: cannot write \(No space left on device\)"):
        result.save(tmp_path, "plate")
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".part")]


def test_non_utf8_toml_is_named(plate, tmp_path):
    _asset(plate, tmp_path / "assets", "rock")
    (tmp_path / "assets" / "meshbake.toml").write_bytes(b"size = 16\n# caf\xe9\n")
    assert_one_line_error(run_cli("batch", tmp_path / "assets", "-o", tmp_path / "out"), 2, "meshbake.toml",
                          "UTF-8")


@pytest.mark.parametrize("case, needle", [
    ("cycle", "cycle"), ("draco", "KHR_draco_mesh_compression"), ("meshopt", "EXT_meshopt_compression"),
    ("past_end", "past the end"), ("not_json", "JSON"), ("truncated", "truncated")])
def test_gltf_problems_are_one_line_errors(tmp_path, case, needle):
    doc, data = _quad_doc()
    if case == "cycle":
        doc["nodes"] = [{"mesh": 0, "children": [1]}, {"children": [0]}]
    elif case == "draco":
        doc["extensionsUsed"] = doc["extensionsRequired"] = ["KHR_draco_mesh_compression"]
    elif case == "meshopt":
        doc["bufferViews"][0]["extensions"] = {"EXT_meshopt_compression": {"buffer": 0, "byteLength": 48}}
    elif case == "past_end":
        doc["bufferViews"][2]["byteLength"] = 1 << 30
    path = _glb(doc, data, tmp_path / "part.glb")
    if case == "not_json":
        path = tmp_path / "part.gltf"
        path.write_text('{"asset": {"version": "2.0"}, "nodes": [')
    if case == "truncated":
        path.write_bytes(path.read_bytes()[:-30])
    proc = run_cli("bake", path, path, "-o", tmp_path / "out", "--size", "16")
    assert_one_line_error(proc, 1, path.name)
    assert needle.lower() in proc.stderr.lower(), proc.stderr


def test_gltf_sparse_accessors_are_applied_and_uvs_kept_without_a_material(tmp_path):
    doc, data = _quad_doc()
    sparse = np.array([3], np.uint32).tobytes() + np.array([[1, 1, 5]], np.float32).tobytes()
    doc["buffers"][0]["byteLength"] = len(data) + len(sparse)
    doc["bufferViews"] += [{"buffer": 0, "byteOffset": len(data), "byteLength": 4},
                           {"buffer": 0, "byteOffset": len(data) + 4, "byteLength": 12}]
    doc["accessors"][0]["sparse"] = {"count": 1, "indices": {"bufferView": 3, "componentType": 5125},
                                     "values": {"bufferView": 4}}
    mesh = meshbake.load_mesh(_glb(doc, data + sparse, tmp_path / "sparse.glb"))
    want = _POS.astype(np.float64).copy()
    want[3] = (1, 1, 5)
    assert np.array_equal(mesh.vertices, want)
    assert np.allclose(mesh.visual.uv, np.column_stack([_UV[:, 0], 1 - _UV[:, 1]]))  # glTF t -> OBJ v


def test_gltf_node_transforms_match_trimesh(tmp_path):
    doc, data = _quad_doc(nodes=[{"children": [1], "translation": [1, 2, 3]},
                                 {"mesh": 0, "rotation": [0, 0.7071068, 0, 0.7071068], "scale": [2, 2, 2]}])
    path = _glb(doc, data, tmp_path / "moved.glb")
    ours = meshbake.load_mesh(path)
    theirs = trimesh.load(path, force="mesh", process=False)
    assert np.allclose(ours.vertices, theirs.vertices, atol=1e-6)


def test_small_and_broken_files_are_named(tmp_path):
    from meshbake.io.png import write_png

    write_png(tmp_path / "one.png", np.full((1, 1), 0.5))
    assert_one_line_error(run_cli("height2normal", tmp_path / "one.png", "-o", tmp_path / "n.png"), 1,
                          "one.png", "2 x 2")
    m = trimesh.creation.icosphere(2)
    m.export(tmp_path / "full.stl")
    data = (tmp_path / "full.stl").read_bytes()
    (tmp_path / "cut.stl").write_bytes(data[: len(data) // 2])
    proc = run_cli("bake", tmp_path / "cut.stl", tmp_path / "cut.stl", "-o", tmp_path / "out")
    assert_one_line_error(proc, 1, "cut.stl", "truncated binary STL")
    (tmp_path / "ascii.stl").write_text(trimesh.exchange.stl.export_stl_ascii(m))  # not mistaken for binary
    assert len(meshbake.load_mesh(tmp_path / "ascii.stl").faces) == len(m.faces)
    assert len(meshbake.load_mesh(tmp_path / "full.stl").faces) == len(m.faces)
    assert not (tmp_path / "n.png").exists() and not (tmp_path / "out").exists()


# ------------------------------------------------------------------ 4. finite in, finite out

def test_values_that_overflow_are_usage_errors(plate, tmp_path):
    high, low = plate / "plate_high.ply", plate / "plate_low.obj"
    from meshbake.io.png import write_png

    h = write_png(tmp_path / "h.png", np.random.default_rng(1).random((8, 8)), bit_depth=16)
    cases = [("height2normal", h, "-o", tmp_path / "n.png", "--strength", "1e38"),
             ("displace", low, "--height-map", h, "-o", tmp_path / "d.ply", "--scale", "1e300"),
             ("displace", low, "--height-map", h, "-o", tmp_path / "d.ply", "--midlevel", "1e300"),
             ("displace", low, "--height-map", h, "-o", tmp_path / "d.ply", "--max-edge-length", "1e-300"),
             ("displace", low, "--height-map", h, "-o", tmp_path / "d.ply", "--subdivisions", "40"),
             ("bake", high, low, "-o", tmp_path / "out", "--ray-distance", "1e300"),
             ("bake", high, low, "-o", tmp_path / "out", "--threads", "100000"),
             ("preview", low, "-o", tmp_path / "p.png", "--height-scale", "1e300"),
             ("preview", low, "-o", tmp_path / "p.png", "--eye", "1e300,0,0")]
    for args in cases:
        proc = run_cli(*args)
        assert proc.returncode == 2, (args, proc.stderr)
        assert "Traceback" not in proc.stderr and "RuntimeWarning" not in proc.stderr, proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["h.png"]


def test_large_but_finite_scales_write_finite_files(plate, tmp_path):
    from meshbake.io.png import read_png, write_png

    h = write_png(tmp_path / "h.png", np.random.default_rng(2).random((8, 8)), bit_depth=16)
    proc = run_cli("height2normal", h, "-o", tmp_path / "n.png", "--strength", "1e12")
    assert proc.returncode == 0 and "Warning" not in proc.stderr, proc.stderr
    rgb, _ = read_png(tmp_path / "n.png")
    assert np.isfinite(rgb).all() and rgb[..., 2].max() < 0.51  # slopes so steep the normals lie flat
    with pytest.raises(ValueError, match="NaN"):
        write_png(tmp_path / "nan.png", np.full((2, 2), np.nan))
    assert not (tmp_path / "nan.png").exists()


# ------------------------------------------------------------------ 5. memory refusals that hold

def test_the_address_space_limit_is_respected(plate, tmp_path):
    code = ("import resource, sys; resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30)); "
            "from meshbake_cli.main import main; sys.exit(main(sys.argv[1:]))")
    proc = subprocess.run([sys.executable, "-c", code, "bake", plate / "plate_high.ply", plate / "plate_low.obj",
                           "-o", tmp_path / "out", "--size", "8192"], capture_output=True, text=True, cwd=REPO,
                          timeout=120)
    assert_one_line_error(proc, 2, "8192x8192", "GiB available")
    assert not (tmp_path / "out").exists()


def test_cgroup_limits_are_read_v1_and_v2(tmp_path):
    from meshbake.core.memory import cgroup_room

    v2 = tmp_path / "v2"
    (v2 / "farm" / "job").mkdir(parents=True)
    (v2 / "cgroup.controllers").write_text("memory\n")
    (v2 / "farm" / "memory.max").write_text(f"{4 << 30}\n")
    (v2 / "farm" / "memory.current").write_text(f"{1 << 30}\n")
    (v2 / "farm" / "job" / "memory.max").write_text("max\n")
    (tmp_path / "cg2").write_text("0::/farm/job\n")
    assert cgroup_room(tmp_path / "cg2", v2) == 3 << 30
    v1 = tmp_path / "v1" / "memory" / "docker" / "abc"
    v1.mkdir(parents=True)
    (v1 / "memory.limit_in_bytes").write_text(f"{2 << 30}\n")
    (v1 / "memory.usage_in_bytes").write_text(f"{1 << 29}\n")
    (tmp_path / "cg1").write_text("5:cpu:/docker/abc\n4:memory:/docker/abc\n")
    assert cgroup_room(tmp_path / "cg1", tmp_path / "v1") == (2 << 30) - (1 << 29)
    (tmp_path / "cg0").write_text("4:memory:/\n")
    assert cgroup_room(tmp_path / "cg0", tmp_path / "nothing") is None


def _png(width, height, idat: bytes) -> bytes:
    def chunk(kind, body):
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(body, zlib.crc32(kind)))

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", idat) + chunk(b"IEND", b"")


def test_an_image_is_checked_against_its_decoded_size_before_decoding(tmp_path, monkeypatch):
    from meshbake.core import memory
    from meshbake.io.png import read_png, write_png

    bomb = tmp_path / "bomb.png"
    bomb.write_bytes(_png(13000, 13000, zlib.compress(b"\0" * (3 * 13000 + 1) * 100, 9)))
    proc = run_cli("height2normal", bomb, "-o", tmp_path / "n.png")
    assert_one_line_error(proc, 1, "bomb.png", "13000x13000")
    small = write_png(tmp_path / "small.png", np.zeros((64, 64, 3)))
    jpeg = tmp_path / "small.jpg"
    from PIL import Image

    Image.new("RGB", (64, 64)).save(jpeg)
    monkeypatch.setattr(memory, "available_bytes", lambda: 1 << 20)
    for path in (small, jpeg):
        with pytest.raises(InputError, match="GiB available"):
            read_png(path)


# ------------------------------------------------------------------ 6. signals

def _popen(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "meshbake_cli.main", *map(str, args)], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def _no_part_files(folder: Path) -> bool:
    return not [p for p in folder.rglob("*") if p.name.endswith(".part")] if folder.exists() else True


def test_sigterm_during_a_bake_cleans_up(plate, tmp_path):
    out = tmp_path / "out"
    proc = _popen("bake", plate / "plate_high.ply", plate / "plate_low.obj", "-o", out, "--size", "4096",
                  "--samples", "16", "--maps", "normal,object-normal,height")
    _wait_for_threads(proc.pid, 4)  # the bake's pools are up: it is past start-up, into the work
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert "Traceback" not in err and len([l for l in err.splitlines() if l.strip()]) == 1, err
    assert _no_part_files(out) and not (out / "plate_normal.png").exists()


def _wait_for_threads(pid: int, count: int, limit: float = 30.0) -> None:
    """Wait until the process runs at least ``count`` threads."""
    end = time.monotonic() + limit
    while time.monotonic() < end:
        try:
            if len(list(Path(f"/proc/{pid}/task").iterdir())) >= count:
                return
        except OSError:
            return
        time.sleep(0.02)


def _wait_for_mapped(pid: int, needle: str, limit: float = 30.0) -> None:
    """Wait until the process has loaded a shared library whose path contains ``needle``."""
    end = time.monotonic() + limit
    while time.monotonic() < end:
        try:
            if needle in Path(f"/proc/{pid}/maps").read_text():
                return
        except OSError:
            return
        time.sleep(0.005)


def test_ctrl_c_during_start_up_exits_130_quietly(plate, tmp_path):
    # numpy loads while meshbake imports, after meshbake_cli is first imported; the interpreter's
    # own first ~30 ms before that are Python's.
    for needle in ("_multiarray_umath", "embree"):
        proc = _popen("bake", plate / "plate_high.ply", plate / "plate_low.obj", "-o", tmp_path / "out")
        _wait_for_mapped(proc.pid, needle)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 130 and "Traceback" not in err, err
        assert not (tmp_path / "out").exists()


def test_sigterm_stops_a_batch_and_its_workers(plate, tmp_path):
    import psutil

    for name in ("a", "b", "c"):
        _asset(plate, tmp_path / "assets", name)
    out = tmp_path / "out"
    proc = _popen("batch", tmp_path / "assets", "-o", out, "--size", "2048", "--samples", "16", "-q",
                  "--jobs", "2", start_new_session=True)
    # Signal once both workers are baking (forked by the pool's fork server, so grandchildren), not after
    # a fixed sleep: a 2048 map with 16 samples keeps them busy for many seconds after that.
    parent, end = psutil.Process(proc.pid), time.monotonic() + 60
    while time.monotonic() < end and proc.poll() is None:
        family = parent.children(recursive=True)
        if sum(1 for p in family if p.ppid() != proc.pid) >= 2:
            break
        time.sleep(0.02)
    assert proc.poll() is None, proc.communicate()
    assert sum(1 for p in family if p.ppid() != proc.pid) >= 2, family
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143 and "Traceback" not in err, err
    gone, alive = psutil.wait_procs(family, timeout=20)
    assert not alive, alive
    assert _no_part_files(out)
    state = out / ".meshbake-batch-state.json"
    if state.exists():
        json.loads(state.read_text())


# ------------------------------------------------------------------ 7. farm-friendly files

@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_outputs_respect_the_umask(plate, tmp_path, umask, mode, monkeypatch):
    # The umask is process state, which meshbake reads once per process (core.atomic): the command runs
    # in-process, as a fresh process would, with that reading forgotten.
    from meshbake.core import atomic

    monkeypatch.setattr(atomic, "_mode", None)
    out = tmp_path / "out"
    old = os.umask(umask)
    try:
        proc = run_cli("bake", plate / "plate_high.ply", plate / "plate_low.obj", "-o", out, "--size", "16")
    finally:
        os.umask(old)
    assert proc.returncode == 0, proc.stderr
    modes = {p.name: stat.S_IMODE(p.stat().st_mode) for p in out.iterdir()}
    assert modes and set(modes.values()) == {mode}, modes


def test_every_asset_is_in_the_report_even_with_a_newline_in_its_name(plate, tmp_path, batch_in_process):
    _asset(plate, tmp_path / "assets", "ro\nck")
    _asset(plate, tmp_path / "assets", "plain")
    report = _batch(tmp_path / "assets", tmp_path / "out")
    assert sorted(a["id"] for a in report["assets"]) == ["plain", "ro\nck"]
    assert report["counts"]["baked"] == 2


# ------------------------------------------------------------------ 8. the library is as strict as the CLI

@pytest.mark.parametrize("kwargs, needle", [
    ({"high": np.zeros((3, 3))}, "high"), ({"low": None}, "low"), ({"maps": 7}, "maps"),
    ({"padding": "x"}, "padding"), ({"size": True}, "size"), ({"padding": 1.5}, "padding"),
    ({"unwrap_timeout": -1}, "unwrap-timeout"), ({"samples": True}, "samples"), ({"threads": 0}, "threads"),
    ({"ray_distance": float("nan")}, "ray-distance"), ({"maps": [1, 2]}, "maps"), ({"size": "x"}, "size"),
    ({"keep_backfaces": "yes"}, "keep-backfaces"), ({"normal_convention": 3}, "convention"),
    ({"cage": 3}, "cage"), ({"bit_depth": 8.0}, "bit-depth")])
def test_bake_rejects_wrong_types_and_values_with_its_own_errors(plate, kwargs, needle):
    args = {"high": plate / "plate_high.ply", "low": plate / "plate_low.obj", "size": 16, **kwargs}
    with pytest.raises(UsageError, match=needle):
        meshbake.bake(args.pop("high"), args.pop("low"), **args)


def test_the_other_functions_reject_wrong_types_with_their_own_errors(plate):
    calls = [lambda: meshbake.load_mesh(42), lambda: meshbake.tangents(np.zeros(3)),
             lambda: meshbake.tangents(trimesh.creation.box(), method="mikk"),
             lambda: meshbake.tangents(trimesh.creation.box()), lambda: meshbake.load_mesh(np.zeros(3)),
             lambda: meshbake.unwrap(np.zeros((3, 3))), lambda: meshbake.prepare_high(None),
             lambda: meshbake.height_to_normal(None), lambda: meshbake.height_to_normal("h.png"),
             lambda: meshbake.height_to_normal(np.zeros((4, 4)), strength=float("inf")),
             lambda: meshbake.height_to_normal(np.full((4, 4), np.nan)),
             lambda: meshbake.normal_to_height(np.zeros((4, 4))),
             lambda: meshbake.displace(np.zeros(3), np.zeros((4, 4))),
             lambda: meshbake.displace(plate / "plate_low.obj", np.zeros((4, 4)), subdivisions=2.5),
             lambda: meshbake.displace(plate / "plate_low.obj", np.zeros((4, 4)), scheme=None)]
    for call in calls:
        with pytest.raises(UsageError):
            call()


# ------------------------------------------------------------------ what the fuzzer found (benchmarks/fuzz_loaders.py)

@pytest.mark.parametrize("name, data", [
    ("two_coords.obj", b"v 0 0 0\nv 1 0 0\nv 0 10 \nvt 0 0\nvt 1 0\nvt 0 1\nvn 0 0 1\nf 1//11 2/2/1 3/3/1\n"),
    ("empty_v.obj", b"v \nv.00000 -0.01 0.01  0 1\xec\x99\xdf\xcf\xd0\xce\xd0\xce"),
    ("empty_v2.obj", b"v \nv 1 2 3\nf 1 2 1\n")])
def test_fuzzer_findings_are_input_errors(tmp_path, name, data):
    path = tmp_path / name
    path.write_bytes(data)
    with pytest.raises(InputError, match=name):
        meshbake.load_mesh(path)
