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
