"""``meshbake batch``: discovery, settings, isolation of failures, incremental runs, and Dask = local."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from analytic import flat_grid, heightfield_mesh
from helpers import assert_one_line_error, run_cli

from meshbake import batch
from meshbake.core.errors import InputError, UsageError
from meshbake.io.png import read_png


@pytest.fixture(scope="module")
def meshes(tmp_path_factory):
    """Bytes of a tiny high (bumpy plate, ~1.7k triangles), its low (8 triangles, with UVs) and a cage."""
    d = tmp_path_factory.mktemp("meshes")
    heightfield_mesh(30).export(d / "h.ply")
    low = flat_grid(3)
    low.export(d / "l.obj")
    cage = flat_grid(3)
    cage.vertices[:, 2] += 0.1
    cage.export(d / "c.obj")
    return {role: (d / f).read_bytes() for role, f in (("high", "h.ply"), ("low", "l.obj"), ("cage", "c.obj"))}


def put(meshes, folder: Path, name: str, cage=False, high_ext=".ply", low_ext=".obj"):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{name}_high{high_ext}").write_bytes(meshes["high"])
    (folder / f"{name}_low{low_ext}").write_bytes(meshes["low"])
    if cage:
        (folder / f"{name}_cage.obj").write_bytes(meshes["cage"])


def report_of(out: Path) -> dict:
    rep = json.loads((out / "batch_report.json").read_text())
    rep["by_id"] = {a["id"]: a for a in rep["assets"]}
    return rep


def test_tree_with_broken_asset_and_orphan(meshes, tmp_path, batch_in_process):
    a, out = tmp_path / "assets", tmp_path / "out"
    put(meshes, a, "crate")
    put(meshes, a / "props", "rock", cage=True)
    put(meshes, a / "props" / "small", "pebble")
    (a / "broken_high.obj").write_text("this is not\na mesh at all\n")
    (a / "broken_low.obj").write_bytes(meshes["low"])
    (a / "props" / "lonely_low.obj").write_bytes(meshes["low"])
    (a / "meshbake.toml").write_text('size = 32\nmaps = ["normal", "height"]\nsamples = 4\n')
    (a / "props" / "meshbake.toml").write_text('size = "64x32"\n')  # nearer: wins for size only
    proc = run_cli("batch", a, "-o", out, "--jobs", "2", "--samples", "1")
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    rep = report_of(out)
    assert rep["counts"] == {"total": 5, "baked": 3, "failed": 1, "skipped": 0, "unpaired": 1}
    for aid, stem, size in (("crate", out / "crate", (32, 32)), ("props/rock", out / "props" / "rock", (64, 32)),
                            ("props/small/pebble", out / "props" / "small" / "pebble", (64, 32))):
        e = rep["by_id"][aid]
        assert e["status"] == "baked" and e["reason"] == "new"
        assert e["settings"]["samples"] == 1 and e["settings"]["maps"] == ["normal", "height"]
        assert e["hit_fraction"] == pytest.approx(1.0) and e["rays"] == size[0] * size[1]
        assert e["timings_s"]["total"] > 0 and e["warnings"] == []
        img, _ = read_png(f"{stem}_normal.png")
        assert img.shape[:2] == (size[1], size[0])
        assert Path(f"{stem}_height.png").is_file() and Path(f"{stem}.glb").is_file()
    assert not (out / "crate_normal_object.png").exists()
    assert rep["by_id"]["props/rock"]["cage"] == "props/rock_cage.obj"
    rock = json.loads((out / "props" / "rock_report.json").read_text())
    assert rock["ray_distance_source"] == "cage"
    broken = rep["by_id"]["broken"]
    assert broken["status"] == "failed" and broken["reason"].startswith("broken_high.obj:")
    lonely = rep["by_id"]["props/lonely"]
    assert lonely["status"] == "unpaired" and "props/lonely_low.obj" in lonely["reason"]
    # Summary table on stdout; stderr is not a terminal here, so plain log lines instead of a bar.
    assert "broken_high.obj" in proc.stdout and "1 failed" in proc.stdout and "1 unpaired" in proc.stdout
    assert "baked props/rock" in proc.stderr and "failed broken" in proc.stderr and "ETA" in proc.stderr


def test_second_run_skips_and_one_changed_input_rebakes(meshes, tmp_path, request):
    a, out = tmp_path / "assets", tmp_path / "out"
    for i in range(4):
        put(meshes, a / f"set{i % 2}", f"prop{i}")
    (a / "meshbake.toml").write_text("size = 32\n")
    t0 = time.perf_counter()
    first = run_cli("batch", a, "-o", out, "--jobs", "2")
    first_s = time.perf_counter() - t0
    assert first.returncode == 0, first.stderr
    r1 = report_of(out)
    assert r1["counts"]["baked"] == 4 and r1["processes"] == 4

    t0 = time.perf_counter()
    second = run_cli("batch", a, "-o", out, "--jobs", "2")
    second_s = time.perf_counter() - t0
    assert second.returncode == 0, second.stderr
    r2 = report_of(out)
    assert r2["counts"]["skipped"] == 4 and r2["processes"] == 0
    assert all(e["reason"] == "unchanged" for e in r2["assets"])
    # The run itself (plan + bake, in the command's process) is a small fraction of the first; the whole
    # command, interpreter start-up included, is faster too.
    assert r2["timings_s"]["total"] < 0.2 * r1["timings_s"]["total"], (r1["timings_s"], r2["timings_s"])
    assert second_s < first_s, (first_s, second_s)

    low = a / "set1" / "prop1_low.obj"
    low.write_bytes(low.read_bytes() + b"# touched\n")  # new content, same geometry
    same = a / "set0" / "prop0_high.ply"
    os.utime(same, (time.time() + 10, time.time() + 10))  # mtime only: content hash unchanged
    request.getfixturevalue("batch_in_process")  # the first run judged the pool; this one judges the plan
    third = run_cli("batch", a, "-o", out, "--jobs", "2")
    assert third.returncode == 0, third.stderr
    r3 = report_of(out)
    assert [e["id"] for e in r3["assets"] if e["status"] == "baked"] == ["set1/prop1"]
    assert r3["by_id"]["set1/prop1"]["reason"] == "low changed"
    assert r3["counts"]["skipped"] == 3

    # --dry-run says what would be baked and why, and writes nothing.
    (out / "set0" / "prop2_normal.png").unlink()
    before = (out / "batch_report.json").read_bytes()
    dry = run_cli("batch", a, "-o", out, "--dry-run", "--size", "64")
    assert dry.returncode == 0, dry.stderr
    assert dry.stdout.count("settings changed: size") == 4 and "4 to bake" in dry.stdout
    assert (out / "batch_report.json").read_bytes() == before
    jobs = batch.plan(a, out)
    reasons = {j.id: (j.action, j.reason) for j in jobs}
    assert reasons["set0/prop2"] == ("bake", "outputs missing: prop2_normal.png")
    assert reasons["set0/prop0"] == ("skip", "unchanged")
    assert {j.action for j in batch.plan(a, out, force=True)} == {"bake"}


BETA_SEGFAULTS = """
import os, signal
import meshbake.baking.pipeline as pipeline

def bake(high, low, *args, _bake=pipeline.bake, **kwargs):  # the worker baking asset beta dies
    if os.path.basename(str(low)).startswith("beta_"):
        os.kill(os.getpid(), signal.SIGSEGV)
    return _bake(high, low, *args, **kwargs)

pipeline.bake = bake
"""


def test_crashed_worker_fails_only_its_asset(meshes, tmp_path, child_patch):
    a, out = tmp_path / "assets", tmp_path / "out"
    for name in ("alpha", "beta", "gamma"):
        put(meshes, a, name)
    proc = run_cli("batch", a, "-o", out, "--jobs", "2", "--size", "32", env=child_patch(BETA_SEGFAULTS))
    assert proc.returncode == 1, proc.stderr
    rep = report_of(out)
    assert rep["by_id"]["beta"]["status"] == "failed"
    assert rep["by_id"]["beta"]["reason"] == "worker crashed (signal SIGSEGV)"
    assert rep["by_id"]["alpha"]["status"] == rep["by_id"]["gamma"]["status"] == "baked"
    assert "Traceback" not in proc.stderr
    assert [j.reason for j in batch.plan(a, out, options={"size": 32}) if j.action == "bake"] == \
        ["failed last time: worker crashed (signal SIGSEGV)"]
    from meshbake.batch.executors import crash_reason

    assert "out of memory" in crash_reason(-9) and crash_reason(-6) == "worker crashed (signal SIGABRT)"


def test_dask_executor_matches_local(meshes, tmp_path):
    distributed = pytest.importorskip("distributed")
    a = tmp_path / "assets"
    put(meshes, a, "crate")
    put(meshes, a / "props", "rock", cage=True)
    (a / "meshbake.toml").write_text('size = "24x16"\nmaps = "normal,object-normal,height"\n')
    local = batch.run(batch.plan(a, tmp_path / "local"), workers=2)
    assert local["counts"]["baked"] == 2
    # Each task bakes in a child process of its Dask worker, so a worker thread in this process will do.
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None) as c:
        proc = run_cli("batch", a, "-o", tmp_path / "dask", "--executor", "dask", "--scheduler",
                       c.scheduler_address)
    assert proc.returncode == 0, proc.stderr
    # Its own LocalCluster, for one asset (the one with a cage, in a subfolder): each task is an interpreter.
    rock = [j for j in batch.plan(a, tmp_path / "dask1") if j.id == "props/rock"]
    started = batch.run(rock, executor="dask", workers=1)
    assert report_of(tmp_path / "dask")["executor"] == started["executor"] == "dask"
    pngs = sorted(p.relative_to(tmp_path / "local") for p in (tmp_path / "local").rglob("*.png"))
    assert len(pngs) == 6
    for other, n in (("dask", 2), ("dask1", 1)):
        assert report_of(tmp_path / other)["counts"]["baked"] == n
        for rel in pngs if n == 2 else [r for r in pngs if r.parts[0] == "props"]:
            ref, _ = read_png(tmp_path / "local" / rel)
            got, _ = read_png(tmp_path / other / rel)
            assert np.array_equal(ref, got), (other, rel)
        for glb in (tmp_path / "local").rglob("*.glb"):
            if n == 2 or glb.parent.name == "props":
                assert glb.read_bytes() == (tmp_path / other / glb.relative_to(tmp_path / "local")).read_bytes()


def test_discovery(meshes, tmp_path):
    a = tmp_path / "assets"
    put(meshes, a, "Rock", high_ext=".PLY", low_ext=".OBJ")
    (a / "Rock_high.PLY").rename(a / "Rock_HIGH.PLY")  # case-insensitive suffixes
    (a / "Rock_low.OBJ").rename(a / "rock_Low.OBJ")
    put(meshes, a / "sub", "twin")
    (a / "sub" / "twin_high.obj").write_bytes(b"v 0 0 0\n")  # a second high: ambiguous
    (a / "sub" / "solo_high.ply").write_bytes(meshes["high"])
    (a / "sub" / "ghost_cage.obj").write_bytes(meshes["cage"])
    (a / "sub" / "notes_high.txt").write_text("not a mesh format: ignored")
    put(meshes, a / ".hidden", "secret")
    put(meshes, a / "out" / "baked", "old")  # OUT inside ASSETS: never discovered
    jobs = batch.plan(a, a / "out")
    assert [(j.id, j.high.name, j.low.name) for j in jobs] == [("rock", "Rock_HIGH.PLY", "rock_Low.OBJ")]
    problems = {p["id"]: p for p in jobs.problems}
    assert problems["sub/twin"]["status"] == "failed" and "several high files" in problems["sub/twin"]["reason"]
    assert problems["sub/solo"]["status"] == "unpaired" and "high without a low" in problems["sub/solo"]["reason"]
    assert problems["sub/ghost"]["status"] == "unpaired" and "cage" in problems["sub/ghost"]["reason"]
    assert set(problems) == {"sub/twin", "sub/solo", "sub/ghost"}

    # Configurable patterns, in the root meshbake.toml or as arguments.
    b = tmp_path / "custom"
    b.mkdir()
    (b / "tree_hp.ply").write_bytes(meshes["high"])
    (b / "tree_lp.obj").write_bytes(meshes["low"])
    (b / "meshbake.toml").write_text('[discover]\nhigh = "*_hp"\nlow = "*_lp"\n')
    assert [j.id for j in batch.plan(b, tmp_path / "o")] == ["tree"]
    (b / "meshbake.toml").unlink()
    assert [j.id for j in batch.plan(b, tmp_path / "o", patterns={"high": "*_hp", "low": "*_lp"})] == ["tree"]
    with pytest.raises(InputError, match="no assets found"):
        batch.plan(b, tmp_path / "o")
    with pytest.raises(InputError, match="no such folder"):
        batch.plan(tmp_path / "missing", tmp_path / "o")


def test_settings_layers_and_errors(meshes, tmp_path):
    a = tmp_path / "assets"
    put(meshes, a / "x" / "y", "deep")
    (a / "meshbake.toml").write_text('size = 32\nray-distance = 0.5\nmaps = ["normal"]\n')
    (a / "x" / "meshbake.toml").write_text("samples = 1\nbit_depth = 16\n")
    (a / "x" / "y" / "meshbake.toml").write_text("samples = 9\n")
    (job,) = batch.plan(a, tmp_path / "out", options={"bit_depth": 8})
    s = job.settings
    got = (s["size"], s["ray_distance"], s["samples"], s["bit_depth"], s["maps"])
    assert got == ([32, 32], 0.5, 9, 8, ["normal"])
    assert len(job.config_files) == 3
    other = tmp_path / "other.toml"
    other.write_text("padding = 3\n")
    (job,) = batch.plan(a, tmp_path / "out", config=other)  # replaces ASSETS/meshbake.toml
    assert (job.settings["padding"], job.settings["size"], job.settings["samples"]) == (3, [1024, 1024], 9)

    for text, needles in (("sizes = 32\n", ("unknown key 'sizes'",)), ("samples = 3\n", ("'samples'", "1, 4, 9")),
                          ("samples = \"4\"\n", ("'samples' must be an integer",)),
                          ("keep_backfaces = 1\n", ("true or false",)), ("size = [\n", ("invalid TOML",)),
                          ("cage = \"c.obj\"\n", ("NAME_cage",))):
        (a / "x" / "meshbake.toml").write_text(text)
        with pytest.raises(UsageError) as exc:
            batch.plan(a, tmp_path / "out")
        for needle in (str(a / "x" / "meshbake.toml"),) + needles:
            assert needle in str(exc.value)
    (a / "x" / "meshbake.toml").write_text("[discover]\nhigh = \"*_hp\"\n")
    with pytest.raises(UsageError, match="only be set in the root"):
        batch.plan(a, tmp_path / "out")
    (a / "x" / "meshbake.toml").write_text("colour = 'red'\n")
    proc = run_cli("batch", a, "-o", tmp_path / "out")
    assert_one_line_error(proc, 2, "meshbake.toml", "unknown key 'colour'")
    assert not (tmp_path / "out").exists()


def test_only_given_flags_override(tmp_path):
    from meshbake_cli.batch_cmd import given_bake_options
    from meshbake_cli.main import build_parser

    args = build_parser().parse_args(["batch", "A", "-o", "O", "--size", "64", "--keep-backfaces"])
    assert given_bake_options(args) == {"size": "64", "keep_backfaces": True}
    args = build_parser().parse_args(["batch", "A", "-o", "O"])
    assert given_bake_options(args) == {}
    assert isinstance(args, argparse.Namespace) and args.jobs is None
    with pytest.raises(UsageError, match="NAME_cage"):
        batch.plan(tmp_path, tmp_path / "o", options={"cage": "c.obj"})


def test_dask_executor_without_distributed_is_a_usage_error(meshes, tmp_path, monkeypatch):
    import sys

    put(meshes, tmp_path / "a", "crate")
    jobs = batch.plan(tmp_path / "a", tmp_path / "out")
    monkeypatch.setitem(sys.modules, "distributed", None)  # as if the [dask] extra were not installed
    with pytest.raises(UsageError, match=r"meshbake\[dask\]"):
        batch.run(jobs, executor="dask")
    with pytest.raises(UsageError, match="dask executor"):
        batch.run(jobs, scheduler="tcp://127.0.0.1:8786")


def test_a_change_that_keeps_size_and_mtime_still_rebakes(meshes, tmp_path):
    from meshbake.batch import state as state_mod

    put(meshes, tmp_path, "rock")
    files = {"high": tmp_path / "rock_high.ply", "low": tmp_path / "rock_low.obj"}
    st = state_mod.State(tmp_path / "out")
    before = st.inputs("rock", files, tmp_path)
    low = files["low"]
    stat = low.stat()
    data = bytearray(low.read_bytes())
    data[-2:-1] = b"7" if data[-2:-1] != b"7" else b"8"  # same size, other content
    low.write_bytes(bytes(data))
    os.utime(low, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    after = st.inputs("rock", files, tmp_path)
    assert after["low"]["size"] == before["low"]["size"] and after["low"]["mtime_ns"] == before["low"]["mtime_ns"]
    assert after["low"]["sha256"] != before["low"]["sha256"]
    assert state_mod._changed_inputs(before, after) == "low changed"


def test_planning_a_rerun_imports_no_mesh_library(meshes, tmp_path):
    """Deciding that assets are up to date needs no trimesh, scipy or embreex (the rerun stays fast)."""
    a, out = tmp_path / "assets", tmp_path / "out"
    put(meshes, a, "crate")
    code = (f"import sys, meshbake.batch as b\njobs = b.plan({str(a)!r}, {str(out)!r})\n"
            "assert [j.action for j in jobs] == ['bake'], jobs\n"
            "print(sorted({k.split('.')[0] for k in sys.modules} & {'trimesh', 'scipy', 'embreex', 'xatlas'}))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"
