"""The README and docs/ stay true: every CLI option is in docs/cli.md with its default, links resolve.

docs/cli.md is checked against the live parser (meshbake_cli.main.build_parser()), walked here on its
own, not through the generator: each option's flags are in a table row of its command's section
(``## NAME``), and an option with a default (not None, False or []) has that default in its row.
"""

from __future__ import annotations

import argparse
import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
CLI_DOC = ROOT / "docs/cli.md"
REGENERATE = "regenerate with: python tools/make_cli_reference.py"


def commands(top: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    found = {"meshbake": top}
    for action in top._actions:
        if action.nargs == argparse.PARSER:
            found.update(action.choices)
    return found


def sections(text: str) -> dict[str, str]:
    """{NAME: text} for each ``## NAME`` heading of docs/cli.md, up to the next ``## ``."""
    parts = re.split(r"^## +(\S+)[^\n]*\n", text, flags=re.M)
    return dict(zip(parts[1::2], parts[2::2]))


def problems(top: argparse.ArgumentParser, text: str) -> list[str]:
    """What docs/cli.md (``text``) lacks of the parser ``top``: one line per missing flag or default."""
    found, docs = [], sections(text)
    for name, parser in commands(top).items():
        section = docs.get(name)
        if section is None:
            found.append(f"no '## {name}' section")
            continue
        rows = [line for line in section.splitlines() if line.startswith("| ")]
        for action in parser._actions:
            if action.help == argparse.SUPPRESS or action.dest == "help" or action.nargs == argparse.PARSER:
                continue
            names = action.option_strings or [action.metavar or action.dest]
            if action.default is argparse.SUPPRESS and action.dest != "version":  # given-only (batch)
                if not all(f"`{n}`" in section for n in names):
                    found.append(f"{name}: {names[-1]} not mentioned")
                continue
            row = next((r for r in rows if all(f"`{n}`" in r.split(" | ")[0] for n in names)), None)
            if row is None:
                found.append(f"{name}: no row for {', '.join(names)}")
            elif action.default not in (None, False, [], argparse.SUPPRESS) and str(action.default) not in row:
                found.append(f"{name}: {names[-1]} row lacks its default {action.default!r}")
    return found


@pytest.fixture(scope="module")
def parser():
    from meshbake_cli.main import build_parser

    return build_parser()


def test_every_option_is_in_the_reference_with_its_default(parser):
    missing = problems(parser, CLI_DOC.read_text(encoding="utf-8"))
    assert not missing, f"docs/cli.md is out of date ({REGENERATE}):\n" + "\n".join(missing)


def test_the_check_catches_a_new_option_and_a_changed_default():
    from meshbake_cli.main import build_parser

    parser, text = build_parser(), CLI_DOC.read_text(encoding="utf-8")
    before = problems(parser, text)
    bake = commands(parser)["bake"]
    bake.add_argument("--toy-option", type=int, default=7, help="a toy")
    for action in bake._actions:
        if action.dest == "padding":
            action.default = 17  # documented as 16
    found = [p for p in problems(parser, text) if p not in before]
    assert found == ["bake: --padding row lacks its default 17", "bake: no row for --toy-option"], found


def test_the_generated_reference_is_up_to_date(parser):
    spec = importlib.util.spec_from_file_location("make_cli_reference", ROOT / "tools/make_cli_reference.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    text = CLI_DOC.read_text(encoding="utf-8")
    assert tool.render(text, parser) == text, f"docs/cli.md is out of date: {REGENERATE}"


def test_readme_is_short_and_its_links_resolve():
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 200
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text)
    local = [link for link in links if not re.match(r"[a-z]+:", link)]
    assert any(link.startswith("docs/") for link in local)
    for page in ("cli", "library", "maps", "conventions", "errors", "benchmarks"):
        assert f"docs/{page}.md" in local, page
    missing = [link for link in local if not (ROOT / link).exists()]
    assert not missing, missing


def test_docs_links_resolve():
    for page in (ROOT / "docs").glob("*.md"):
        for link in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text(encoding="utf-8")):
            if not re.match(r"[a-z]+:", link):
                assert (page.parent / link).exists(), f"{page.name}: {link}"


def test_readme_quick_start_is_what_ci_runs():
    ci = (ROOT / ".ci/run").read_text(encoding="utf-8").strip().splitlines()[-1]
    blocks = re.findall(r"```sh\n(.*?)```", README.read_text(encoding="utf-8"), re.S)
    assert blocks, "no sh block in the README"
    quick = blocks[0].strip().splitlines()
    assert len(quick) == 2 and quick[1] == ci, quick
    assert quick[0].startswith("pip install . && meshbake bake data/")


def test_contact_sheet_is_small():
    sheet = ROOT / "docs/contact_sheet.png"
    assert sheet.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sheet.stat().st_size < 300_000


def test_every_map_is_in_the_readme_and_in_maps_md():
    from meshbake.maps import MAPS

    readme = README.read_text(encoding="utf-8")
    maps_doc = (ROOT / "docs/maps.md").read_text(encoding="utf-8")
    for spec in MAPS.values():
        row = f"| `{spec.cli_name}` |"
        assert row in readme, f"README: no row for map {spec.cli_name}"
        assert row in maps_doc and spec.suffix in maps_doc, f"docs/maps.md: no row for map {spec.cli_name}"


def test_every_command_is_in_the_readme(parser):
    readme = README.read_text(encoding="utf-8")
    for name in commands(parser):
        if name != "meshbake":
            assert f"| `meshbake {name}` |" in readme, f"README: no row for meshbake {name}"


def test_flags_named_in_the_docs_exist(parser):
    """A flag renamed in the parser but still named in the prose (`--old-flag`) is caught."""
    known = {o for p in commands(parser).values() for a in p._actions for o in a.option_strings}
    for page in [README, *sorted((ROOT / "docs").glob("*.md"))]:
        if page.name == "benchmarks.md":  # the benchmark scripts' own flags
            continue
        named = set(re.findall(r"`(--[a-z][a-z0-9-]*)", page.read_text(encoding="utf-8")))
        assert named <= known, f"{page.name} names flags no command has: {sorted(named - known)}"
