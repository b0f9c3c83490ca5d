"""Options shared by several commands, and output helpers."""

from __future__ import annotations

import sys


def add_common(p) -> None:
    p.add_argument("--quiet", "-q", action="store_true", help="print nothing but errors")
    p.add_argument("--debug", action="store_true", help="show a traceback on error")


def show_progress(args) -> bool:
    return not args.quiet and sys.stderr.isatty()


def info(args, message: str) -> None:
    if not args.quiet:
        print(message, file=sys.stderr)


def mesh_output(out, inputs):
    """``-o`` of a command that writes one mesh, checked before the work: its format, and that it is no input."""
    from pathlib import Path

    from meshbake.core.errors import UsageError
    from meshbake.core.paths import check_outputs
    from meshbake.io.export import FORMATS

    out = Path(out)
    if out.suffix.lower() not in FORMATS:
        raise UsageError(f"{out}: output format must be one of {', '.join(FORMATS)}")
    check_outputs([out], inputs)
    return out
