"""``meshbake`` command: parse, call the library, turn errors into one line and an exit code."""

from __future__ import annotations

import argparse
import os
import signal
import sys
import traceback

from meshbake.core.errors import MeshbakeError, UsageError

from . import bake_cmd, batch_cmd, decimate_cmd, displace_cmd, height_cmd, preview_cmd

COMMANDS = (bake_cmd, decimate_cmd, displace_cmd, height_cmd, batch_cmd, preview_cmd)  # each adds its sub-commands


class _Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors (exit 2) instead of usage + message.

    ``_fail`` prints the "meshbake: error: " prefix; a sub-command's errors name it once ("bake: ...").
    """

    def error(self, message):
        command = self.prog.split(" ", 1)[1] if " " in self.prog else ""
        raise UsageError(f"{command}: {message}" if command else message)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="meshbake", description="Bake normal and height maps from a high-poly mesh onto a "
                     "low-poly mesh.")
    parser.add_argument("--version", action="version", version=_version())
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for module in COMMANDS:
        module.add_parser(sub)
    return parser


def _version() -> str:
    from meshbake.core.version import __version__

    return f"meshbake {__version__}"


def main(argv=None) -> int:
    from meshbake.core import signals

    argv = sys.argv[1:] if argv is None else list(argv)
    debug = "--debug" in argv
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)  # SIGTERM from a scheduler cleans up like Ctrl-C
    try:
        args = build_parser().parse_args(argv)
        if args.command is None:
            build_parser().print_help(sys.stderr)
            return 2
        return int(args.run(args) or 0)
    except UsageError as exc:
        return _fail(exc, 2, debug)
    except MeshbakeError as exc:
        return _fail(exc, 1, debug)
    except KeyboardInterrupt as exc:
        terminated = isinstance(exc, signals.Terminated)
        print("meshbake: terminated" if terminated else "meshbake: interrupted", file=sys.stderr)
        return 143 if terminated else 130
    except MemoryError as exc:
        return _fail(MeshbakeError("out of memory (try a smaller --size or fewer --samples)"), 1, debug, exc)
    except Exception as exc:  # a bug or an unforeseen input: still one line, traceback with --debug
        return _fail(MeshbakeError(f"internal error: {type(exc).__name__}: {exc} (rerun with --debug)"), 1,
                     debug, exc)


def _interrupt(signum, frame):
    """Ctrl-C raises KeyboardInterrupt and SIGTERM ``signals.Terminated``, except while trimesh imports:
    its optional imports catch BaseException and would swallow either, and the bake would go on. Meshes
    load (so trimesh imports) before anything is written: then leave at once, quietly, as during start-up."""
    from meshbake.core import signals

    spec = getattr(sys.modules.get("trimesh"), "__spec__", None)
    if getattr(spec, "_initializing", False):
        sys.stderr.write("meshbake: interrupted\n" if signum == signal.SIGINT else "meshbake: terminated\n")
        sys.stderr.flush()
        os._exit(130 if signum == signal.SIGINT else 128 + signum)
    raise KeyboardInterrupt if signum == signal.SIGINT else signals.Terminated()


def _fail(exc, code, debug, original=None) -> int:
    if debug:
        traceback.print_exception(original or exc)
    message = " ".join(str(exc).split())
    print(f"meshbake: error: {message}", file=sys.stderr)
    return code


if __name__ == "__main__":
    sys.exit(main())
