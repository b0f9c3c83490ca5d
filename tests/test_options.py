"""One declaration per option: a toy option added to the table alone shows up everywhere options go.

The five places: the CLI flag (``bake`` and ``batch`` parsers), the library keyword and its check,
the meshbake.toml key and its type check, the report's ``settings`` and the ``--help`` text.
"""

from __future__ import annotations

import json

import pytest
from analytic import flat_grid

import meshbake
from meshbake.baking import options as table
from meshbake.core.errors import UsageError
from meshbake.core.options import Option

TOY = Option("toy_level", int, 3, "how toy the bake is", lo=0, hi=7, metavar="L")


@pytest.fixture
def toy(monkeypatch):
    monkeypatch.setitem(table.OPTIONS, TOY.name, TOY)  # the one place
    return TOY


@pytest.fixture(scope="module")
def plane(tmp_path_factory):
    d = tmp_path_factory.mktemp("plane")
    high = flat_grid(2)
    high.apply_translation([0.0, 0.0, 0.01])
    high.export(d / "plane_high.ply")
    flat_grid(2).export(d / "plane_low.obj")
    return d / "plane_high.ply", d / "plane_low.obj"


def _help(argv, capsys) -> str:
    from meshbake_cli.main import build_parser

    with pytest.raises(SystemExit):
        build_parser().parse_args([*argv, "--help"])
    return " ".join(capsys.readouterr().out.split())  # argparse wraps lines


def test_a_toy_option_is_a_flag_of_bake_and_batch_with_its_help_and_default(toy, capsys):
    from meshbake_cli.batch_cmd import given_bake_options
    from meshbake_cli.main import build_parser

    for command in (["bake"], ["batch"]):
        assert "--toy-level L how toy the bake is, 0 to 7 (default 3)" in _help(command, capsys)
    assert "| `--toy-level` | how toy the bake is, 0 to 7 (default 3) |" in table.options_markdown()
    args = build_parser().parse_args(["bake", "H", "L", "-o", "O"])
    assert args.toy_level == 3
    assert build_parser().parse_args(["bake", "H", "L", "-o", "O", "--toy-level", "5"]).toy_level == 5
    assert given_bake_options(build_parser().parse_args(["batch", "A", "-o", "O", "--toy-level", "6"])) == \
        {"toy_level": 6}
    assert given_bake_options(build_parser().parse_args(["batch", "A", "-o", "O"])) == {}


def test_a_toy_option_is_a_checked_keyword_of_bake(toy, plane):
    high, low = plane
    for bad, needle in ((8, "toy-level must be between 0 and 7, got 8"), (1.5, "toy-level must be a whole number"),
                        ("2", "toy-level must be a whole number")):
        with pytest.raises(UsageError, match=needle):
            meshbake.bake(high, low, size=4, samples=1, maps="normal", ray_distance=0.1, toy_level=bad)
    r = meshbake.bake(high, low, size=4, samples=1, maps="normal", ray_distance=0.1, toy_level=6)
    assert r.report["settings"]["toy_level"] == 6 and r.settings.toy_level == 6
    r = meshbake.bake(high, low, size=4, samples=1, maps="normal", ray_distance=0.1)
    assert r.report["settings"]["toy_level"] == 3  # not given: its declared default


def test_a_toy_option_reaches_the_report_from_the_command_line(toy, plane, tmp_path, capsys):
    from meshbake_cli.main import main

    high, low = plane
    base = ["bake", str(high), str(low), "--size", "4", "--samples", "1", "--maps", "normal", "--ray-distance", "0.1"]
    assert main([*base, "-o", str(tmp_path / "a"), "--toy-level", "9"]) == 2
    assert "toy-level must be between 0 and 7, got 9" in capsys.readouterr().err
    assert not (tmp_path / "a").exists()
    assert main([*base, "-o", str(tmp_path), "--toy-level", "2"]) == 0
    settings = json.loads((tmp_path / "plane_report.json").read_text())["settings"]
    assert settings["toy_level"] == 2
    assert "warning" not in capsys.readouterr().err  # the maps' options not given: no "has no effect"
    assert not {"ao_rays", "thickness_rays"} & set(settings)  # nor in the settings of a bake without them


def test_a_toy_option_is_a_checked_meshbake_toml_key(toy, tmp_path):
    from meshbake.batch.config import Config, settings_key

    (tmp_path / "meshbake.toml").write_text("toy-level = 6\n")
    (tmp_path / "sub").mkdir()
    settings, _ = Config(tmp_path).settings_for("sub")
    assert settings["toy_level"] == 6 and settings_key(settings)["toy_level"] == 6
    (tmp_path / "sub" / "meshbake.toml").write_text("toy_level = 1\n")
    assert Config(tmp_path).settings_for("sub")[0]["toy_level"] == 1  # the nearer file wins
    for text, needle in (("toy_level = 2.5\n", "'toy_level' must be an integer"),
                         ("toy_level = true\n", "'toy_level' must be an integer"),
                         ("toy_level = 8\n", "toy-level must be between 0 and 7")):
        (tmp_path / "sub" / "meshbake.toml").write_text(text)
        with pytest.raises(UsageError, match=needle):
            Config(tmp_path).settings_for("sub")


def test_without_the_toy_option_its_name_is_refused_everywhere(tmp_path):
    from meshbake.batch.config import Config
    from meshbake_cli.main import build_parser

    with pytest.raises(UsageError, match="unknown option 'toy_level'"):
        meshbake.bake("h.ply", "l.obj", toy_level=3)
    with pytest.raises(UsageError, match="unrecognized arguments: --toy-level"):
        build_parser().parse_args(["bake", "H", "L", "-o", "O", "--toy-level", "3"])
    (tmp_path / "meshbake.toml").write_text("toy_level = 3\n")
    with pytest.raises(UsageError, match="unknown key 'toy_level'"):
        Config(tmp_path)


def test_options_that_only_change_speed_are_out_of_the_incremental_key():
    from meshbake.batch.config import settings_key

    key = settings_key({"size": [8, 8], "threads": 4, "unwrap_timeout": 5.0, "samples": 1})
    assert key == {"size": [8, 8], "samples": 1}


def test_every_flag_help_states_its_default(capsys):
    squeezed = "".join(_help(["bake"], capsys).split())  # argparse also breaks lines at hyphens
    for o in table.OPTIONS.values():
        assert o.flag in squeezed and "".join(o.describe().split()) in squeezed, o.name
    assert all("(default" in o.describe() for o in table.OPTIONS.values())
    assert set(meshbake.bake.__doc__.split()) >= {f"{name}:" for name in table.OPTIONS}  # bake's docstring lists them


def test_none_means_the_default_in_the_library(tmp_path):
    """bake(maps=None, normal_convention=None): not given, so the default (or the preset's) value."""
    from analytic import flat_grid, heightfield_mesh

    import meshbake

    r = meshbake.bake(heightfield_mesh(16), flat_grid(2), size=16, samples=1, maps=None, normal_convention=None)
    assert r.settings.maps == ("normal", "object_normal") and r.settings.normal_convention == "opengl"
    u = meshbake.bake(heightfield_mesh(16), flat_grid(2), size=16, samples=1, maps=("normal",),
                      normal_convention=None, preset="unreal")
    assert u.settings.normal_convention == "directx"
