"""The command line: a clean bake, and bad input turned into one line and an exit code."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
from analytic import flat_grid, heightfield_mesh
from helpers import REPO, assert_one_line_error, run_cli


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    d = tmp_path_factory.mktemp("pair")
    heightfield_mesh(60).export(d / "plate_high.ply")
    flat_grid(3).export(d / "plate_low.obj")
    return d / "plate_high.ply", d / "plate_low.obj"


def test_bake_writes_everything(pair, tmp_path):
    high, low = pair
    out = tmp_path / "out"
    proc = run_cli("bake", high, low, "-o", out, "--size", "64x32", "--maps", "normal,object-normal,height,misses")
    assert proc.returncode == 0, proc.stderr
    names = sorted(p.name for p in out.iterdir())
    assert names == ["plate.glb", "plate_height.png", "plate_misses.png", "plate_normal.png",
                     "plate_normal_object.png", "plate_report.json"]
    report = json.loads((out / "plate_report.json").read_text())
    for key in ("settings", "timings_s", "rays", "hit_fraction", "coverage", "maps", "warnings"):
        assert key in report
    assert report["timings_s"]["total"] > 0 and "cast" in report["timings_s"]
    assert report["hit_fraction"] == pytest.approx(1.0) and report["coverage"] == pytest.approx(1.0)
    assert report["maps"]["height"]["min"] < 0 < report["maps"]["height"]["max"]
    assert report["maps"]["normal"]["file"] == "plate_normal.png"
    from PIL import Image

    assert Image.open(out / "plate_normal.png").size == (64, 32)


def garbage_files(d: Path):
    (d / "empty.obj").write_bytes(b"")
    (d / "garbage.ply").write_bytes(os.urandom(3000))
    (d / "noface.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    (d / "nan.obj").write_text("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n")
    (d / "inf.obj").write_text("v 0 0 0\nv inf 0 0\nv 0 1 0\nf 1 2 3\n")


@pytest.mark.parametrize("name, needle", [("missing.obj", "no such file"), ("empty.obj", "empty"),
                                          ("garbage.ply", "garbage.ply"), ("noface.obj", "no faces"),
                                          ("nan.obj", "NaN or infinite"), ("inf.obj", "NaN or infinite")])
def test_bad_mesh_files(pair, tmp_path, name, needle):
    garbage_files(tmp_path)
    high, low = pair
    out = tmp_path / "out"
    for args in ((tmp_path / name, low), (high, tmp_path / name)):
        proc = run_cli("bake", *args, "-o", out, "--size", "32")
        assert_one_line_error(proc, 1, name, needle)
        assert not out.exists() or not any(out.iterdir())


@pytest.mark.parametrize("size", ["0", "-5", "16385", "20000x10", "abc"])
def test_bad_size_is_a_usage_error(pair, tmp_path, size):
    proc = run_cli("bake", *pair, "-o", tmp_path / "out", "--size", size)
    assert_one_line_error(proc, 2, "size")
    assert not (tmp_path / "out").exists()


def test_unknown_option_and_map_are_usage_errors(pair, tmp_path):
    assert_one_line_error(run_cli("bake", *pair, "-o", tmp_path, "--frobnicate"), 2, "frobnicate")
    assert_one_line_error(run_cli("bake", *pair, "-o", tmp_path, "--maps", "normal,shiny"), 2, "shiny")


def test_low_without_uvs_and_unwrap_never(pair, tmp_path):
    ico = trimesh.creation.icosphere(subdivisions=1)
    ico.export(tmp_path / "ball.ply")
    proc = run_cli("bake", pair[0], tmp_path / "ball.ply", "-o", tmp_path / "out", "--unwrap", "never")
    assert_one_line_error(proc, 1, "ball.ply", "no UVs")


def test_meshes_that_do_not_overlap(pair, tmp_path):
    far = heightfield_mesh(30)
    far.apply_translation([100.0, 0, 0])
    far.export(tmp_path / "far_high.ply")
    proc = run_cli("bake", tmp_path / "far_high.ply", pair[1], "-o", tmp_path / "out", "--size", "32")
    assert_one_line_error(proc, 1, "0%", "scale, units and placement")
    assert not (tmp_path / "out").exists()


def test_xatlas_crash_is_a_clear_error(pair, tmp_path, xatlas_crashes_env):
    ico = trimesh.creation.icosphere(subdivisions=1)
    ico.export(tmp_path / "ball.ply")
    proc = run_cli("bake", pair[0], tmp_path / "ball.ply", "-o", tmp_path / "out", "--size", "32",
                   env=xatlas_crashes_env)
    assert_one_line_error(proc, 1, "ball.ply", "xatlas crashed")
    assert not (tmp_path / "out").exists()


def test_debug_shows_traceback(pair, tmp_path):
    proc = run_cli("bake", pair[0], tmp_path / "missing.obj", "-o", tmp_path / "out", "--debug")
    assert proc.returncode == 1 and "Traceback" in proc.stderr


def test_degenerate_and_overlapping_uvs_warn_not_crash(tmp_path):
    high = heightfield_mesh(40)
    low = flat_grid(4)
    uv = low.visual.uv.copy()
    uv[low.faces[0]] = uv[low.faces[0][0]]  # face 0 collapses to a point in UV space
    uv[:, 0] = np.minimum(uv[:, 0], 0.6)  # the right column folds over its neighbours
    low = flat_grid(4, uv=uv)
    high.export(tmp_path / "h.ply")
    low.export(tmp_path / "l.obj")
    proc = run_cli("bake", tmp_path / "h.ply", tmp_path / "l.obj", "-o", tmp_path / "out", "--size", "32")
    assert proc.returncode == 0, proc.stderr
    warnings = json.loads((tmp_path / "out" / "l_report.json").read_text())["warnings"]
    assert any("zero UV area" in w for w in warnings)


def test_bake_too_big_for_memory_is_refused_up_front(pair, monkeypatch):
    import meshbake
    import meshbake.core.memory

    monkeypatch.setattr(meshbake.core.memory, "available_bytes", lambda: 4 << 30)
    with pytest.raises(meshbake.UsageError, match="GiB.*--size"):
        meshbake.bake(*pair, size=8192, maps=("normal", "object_normal", "height"))


# --- start-up and --help -------------------------------------------------------------------------

HEAVY = ("numpy", "trimesh", "scipy", "embreex", "xatlas", "moderngl", "PIL")


def test_help_imports_nothing_heavy():
    """Building the parser and formatting every command's help imports none of the heavy libraries."""
    code = ("import sys, argparse, meshbake_cli.main as m\n"
            "p = m.build_parser(); p.format_help()\n"
            "sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))\n"
            "[c.format_help() for c in sub.choices.values()]\n"
            f"print(sorted({{k.split('.')[0] for k in sys.modules}} & set({HEAVY!r})))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


def _options():
    """(command, action) for every option of every sub-command."""
    import argparse

    from meshbake_cli.main import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return [(name, a) for name, p in sub.choices.items() for a in p._actions
            if a.option_strings and a.help != argparse.SUPPRESS]


def states_its_default(action) -> bool:
    import argparse

    if isinstance(action, (argparse._HelpAction, argparse._VersionAction, argparse._StoreTrueAction,
                           argparse._StoreFalseAction)) or action.required:
        return True  # a flag (off unless given) or required: nothing to default
    return "default" in action.help or "required" in action.help


@pytest.mark.parametrize("command", ["decimate", "displace", "height2normal", "normal2height", "preview",
                                     "batch", "bake"])
def test_every_option_help_states_its_default(command):
    silent = [a.option_strings[0] for name, a in _options() if name == command and not states_its_default(a)]
    assert silent == []


def test_states_its_default_judges():
    import argparse

    p = argparse.ArgumentParser()
    given = [p.add_argument("--a", default=3, help="a number (default 3)"), p.add_argument("--b", default=3, help="b"),
             p.add_argument("--c", action="store_true", help="c"), p.add_argument("--d", required=True, help="d")]
    assert [states_its_default(a) for a in given] == [True, False, True, True]


def test_same_thing_same_flag():
    """A flag that means one thing is spelled one way: the maps a command reads end in -map, -o is the output."""
    flags = {s for _, a in _options() for s in a.option_strings}
    assert "--height" not in flags and {"--height-map", "--normal-map", "--ao-map"} <= flags
    assert all("-o" in a.option_strings for name, a in _options() if "--out" in a.option_strings)


def test_description_lists_the_maps():
    from meshbake.maps import MAPS

    proc = run_cli("--help")
    text = " ".join(proc.stdout.split()).replace("- ", "-")
    assert proc.returncode == 0
    for spec in MAPS.values():
        assert spec.name == "misses" or spec.cli_name in text, spec.cli_name
    for does in ("displace", "height map into a normal map and back", "decimate", "preview", "Dask"):
        assert does in text


def test_in_process_runner_answers_as_the_process_does(pair, tmp_path, monkeypatch):
    # helpers.run_cli calls main() in the test's process; the suite leans on it answering like the real
    # command: the exit code and the streams, for an error and for --help (which exits through SystemExit).
    from helpers import run_cli_process

    monkeypatch.setenv("COLUMNS", "80")  # --help's width, whether or not pytest runs in a terminal
    for args in (("bake", *pair, "-o", tmp_path, "--samples", "3"), ("bake", "--help")):
        inside, real = run_cli(*args), run_cli_process(*args)
        assert (inside.returncode, inside.stdout, inside.stderr) == (real.returncode, real.stdout, real.stderr)
    assert run_cli("bake", "--help").returncode == 0 and "--size" in run_cli("bake", "--help").stdout
