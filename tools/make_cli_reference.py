"""Keep docs/cli.md true to the parser: regenerate its option tables from meshbake_cli.main.build_parser().

    python tools/make_cli_reference.py           # rewrite the generated blocks of docs/cli.md in place
    python tools/make_cli_reference.py --check   # exit 1 if docs/cli.md is out of date

docs/cli.md is prose written by hand around generated blocks, one per command::

    <!-- BEGIN GENERATED: bake -->
    (usage, then a table: option | default | meaning, from the live parser)
    <!-- END GENERATED: bake -->

``<!-- BEGIN GENERATED: meshbake -->`` holds the list of commands. A command with no block yet gets a
new section at the end; a block naming a command that no longer exists is an error. Options given
with ``default=SUPPRESS`` (batch's bake options: only the flags given override meshbake.toml) are
listed in one line after the table, their defaults being those of ``bake``.
"""

from __future__ import annotations

import argparse
import functools
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs/cli.md"
COMMAND = "python tools/make_cli_reference.py"
BLOCK = re.compile(r"(<!-- BEGIN GENERATED: (?P<name>[\w-]+) -->\n).*?(<!-- END GENERATED: (?P=name) -->)", re.S)
WIDTH = 100  # usage lines are wrapped at this width whatever the terminal


def parser():
    sys.path.insert(0, str(ROOT))  # a checkout's meshbake first, as the tests put it
    from meshbake_cli.main import build_parser

    return build_parser()


def subcommands(top: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """{name: parser} of every sub-command, in the order they were added."""
    for action in top._actions:
        if action.nargs == argparse.PARSER:
            return dict(action.choices)
    return {}


def command_help(top: argparse.ArgumentParser) -> dict[str, str]:
    for action in top._actions:
        if action.nargs == argparse.PARSER:
            return {a.dest: a.help for a in action._get_subactions()}
    return {}


def documented(p: argparse.ArgumentParser) -> list[argparse.Action]:
    """The options a user can give: not -h, not hidden, not the sub-command dispatcher."""
    return [a for a in p._actions
            if a.help != argparse.SUPPRESS and a.dest != "help" and a.nargs != argparse.PARSER]


def has_default(action: argparse.Action) -> bool:
    """True when the option has a default worth stating (not None, False, [], nor given-only)."""
    d = action.default
    return d is not None and d is not False and d != [] and d is not argparse.SUPPRESS


def expand_help(action: argparse.Action, prog: str) -> str:
    """The help text as --help prints it (%(default)s and the like filled in), on one line."""
    text = action.help or ""
    if "%" in text:
        params = {k: v for k, v in vars(action).items() if v is not argparse.SUPPRESS}
        if params.get("choices") is not None:
            params["choices"] = ", ".join(map(str, params["choices"]))
        text = text % dict(params, prog=prog)
    return " ".join(text.split())


def flags(action: argparse.Action) -> str:
    if not action.option_strings:
        return f"`{cell(action.metavar or action.dest)}`"
    value = ""
    if action.nargs != 0:
        if action.choices is not None:
            value = " " + "|".join(map(str, action.choices))
        else:
            value = " " + (action.metavar or action.dest.upper())
    names = ", ".join(f"`{o}`" for o in action.option_strings)
    return names + cell(value)


def default_cell(action: argparse.Action) -> str:
    if has_default(action):
        return f"`{action.default}`"
    return "off" if action.default is False else ""


def cell(text: str) -> str:
    return text.replace("|", "\\|")


def usage(p: argparse.ArgumentParser) -> str:
    p.formatter_class = functools.partial(argparse.HelpFormatter, width=WIDTH)
    return p.format_usage().strip()


def table(p: argparse.ArgumentParser) -> str:
    actions = documented(p)
    given_only = [a for a in actions if a.default is argparse.SUPPRESS and a.dest != "version"]
    shown = [a for a in actions if a not in given_only]
    lines = ["```", usage(p), "```", "", "| option | default | meaning |", "|---|---|---|"]
    lines += [f"| {flags(a)} | {default_cell(a)} | {cell(expand_help(a, p.prog))} |" for a in shown]
    if given_only:
        lines += ["", "Also every `bake` option, with `bake`'s defaults; only the ones given override "
                      "`meshbake.toml`: " + ", ".join(f"`{o}`" for a in given_only for o in a.option_strings[-1:])
                  + "."]
    return "\n".join(lines) + "\n"


def commands_table(top: argparse.ArgumentParser) -> str:
    lines = ["| command | what it does |", "|---|---|"]
    lines += [f"| [`meshbake {name}`](#{name}) | {cell(text)} |" for name, text in command_help(top).items()]
    return "\n".join(lines) + "\n"


def blocks(top: argparse.ArgumentParser) -> dict[str, str]:
    out = {"meshbake": commands_table(top) + "\n" + table(top)}
    out.update({name: table(p) for name, p in subcommands(top).items()})
    return out


def render(text: str, top: argparse.ArgumentParser) -> str:
    """docs/cli.md's text with every generated block rewritten from the parser ``top``."""
    fresh = blocks(top)
    unknown = sorted(set(m["name"] for m in BLOCK.finditer(text)) - set(fresh))
    if unknown:
        raise SystemExit(f"{DOC}: generated block for a command that does not exist: {', '.join(unknown)}")
    text = BLOCK.sub(lambda m: m[1] + fresh[m["name"]] + m[3], text)
    for name in fresh:
        if f"<!-- BEGIN GENERATED: {name} -->" not in text:
            text += (f"\n## {name}\n\n<!-- BEGIN GENERATED: {name} -->\n{fresh[name]}"
                     f"<!-- END GENERATED: {name} -->\n")
    return text


def main(argv=None) -> int:
    args = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    args.add_argument("--check", action="store_true", help="exit 1 if docs/cli.md is out of date")
    check = args.parse_args(argv).check
    old = DOC.read_text(encoding="utf-8") if DOC.exists() else "# Command reference\n"
    new = render(old, parser())
    if check:
        if new != old:
            print(f"{DOC} is out of date: regenerate with {COMMAND}", file=sys.stderr)
            return 1
        return 0
    DOC.write_text(new, encoding="utf-8")
    print(f"wrote {DOC}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
