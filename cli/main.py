"""``meshbake`` command: parse, call the library, turn errors into one line and an exit code."""

from __future__ import annotations

import argparse
import os
import signal
import sys
import traceback

from meshbake.core.errors import MeshbakeError, UsageError

from . import bake_cmd, batch_cmd, decimate_cmd, displace_cmd, height_cmd, preview_cmd, report_cmd

COMMANDS = (bake_cmd, decimate_cmd, displace_cmd, height_cmd, batch_cmd, preview_cmd, report_cmd)  # each adds its sub-commands


# What each command's run() imports first, loaded while a Ctrl-C still just leaves (meshbake_cli/__init__):
# trimesh catches BaseException around its optional imports and would swallow a KeyboardInterrupt.
LIBRARIES = {"bake": ("numpy", "trimesh", "embreex", "meshbake.baking.pipeline"),
             "batch": ("numpy", "meshbake.batch"),
             "displace": ("numpy", "trimesh", "meshbake.height.displacement"),
             "decimate": ("numpy", "trimesh", "meshbake.remesh.decimate"),
             "height2normal": ("numpy", "meshbake.height.heightmap"),
             "normal2height": ("numpy", "meshbake.height.heightmap"),
             "preview": ("numpy", "trimesh", "meshbake.preview"),
             "report": ("numpy", "trimesh", "meshbake.report.page")}


class _Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors (exit 2) instead of usage + message.

    ``_fail`` prints the "meshbake: error: " prefix; a sub-command's errors name it once ("bake: ...").
    """

    def error(self, message):
        command = self.prog.split(" ", 1)[1] if " " in self.prog else ""
        raise UsageError(f"{command}: {message}" if command else message)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="meshbake", description=description())
    parser.add_argument("--version", action="version", version=_version())
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for module in COMMANDS:
        module.add_parser(sub)
    return parser


def description() -> str:
    """What meshbake does today; the maps come from the registry (light: no numpy)."""
    from meshbake.maps import MAPS

    maps = ", ".join(m.cli_name for m in MAPS.values() if m.name != "misses")  # misses: a debug mask
    return (f"Bake maps from a high-poly mesh onto a low-poly mesh ({maps}); displace a mesh by a height map; "
            "turn a height map into a normal map and back; decimate a mesh; preview a mesh with its maps in "
            "OpenGL; bake a folder of assets incrementally, locally or on Dask.")


def _version() -> str:
    from meshbake.core.version import __version__

    return f"meshbake {__version__}"


def main(argv=None) -> int:
    from meshbake.core import signals

    argv = sys.argv[1:] if argv is None else list(argv)
    debug = "--debug" in argv
    try:
        args = build_parser().parse_args(argv)
        if args.command is None:
            build_parser().print_help(sys.stderr)
            return 2
        _load(LIBRARIES.get(args.command, ()))
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signals.install()  # SIGTERM from a scheduler cleans up like Ctrl-C
        return int(args.run(args) or 0)
    except UsageError as exc:
        return _fail(exc, 2, debug)
    except MeshbakeError as exc:
        return _fail(exc, 1, debug)
    except KeyboardInterrupt as exc:
        terminated = isinstance(exc, signals.Terminated)
        if debug:
            traceback.print_exception(exc)
        print("meshbake: terminated" if terminated else "meshbake: interrupted", file=sys.stderr)
        return 143 if terminated else 130
    except MemoryError as exc:
        return _fail(MeshbakeError("out of memory (try a smaller --size or fewer --samples)"), 1, debug, exc)
    except Exception as exc:  # a bug or an unforeseen input: still one line, traceback with --debug
        return _fail(MeshbakeError(f"internal error: {type(exc).__name__}: {exc} (rerun with --debug)"), 1,
                     debug, exc)


def _load(modules) -> None:
    import importlib

    for name in modules:
        importlib.import_module(name)


def cli() -> None:
    """The ``meshbake`` command: ``main``, then leave; after a Ctrl-C or SIGTERM, at once (bands still
    running on worker threads are not waited for: the main thread has already cleaned up)."""
    code = main()
    if code in (130, 143) and _bands_running():
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


def _bands_running() -> bool:
    import threading

    return any(t.name.startswith("ThreadPoolExecutor") and t.is_alive() for t in threading.enumerate())


def _fail(exc, code, debug, original=None) -> int:
    if debug:
        traceback.print_exception(original or exc)
    message = " ".join(str(exc).split())
    print(f"meshbake: error: {message}", file=sys.stderr)
    return code


if __name__ == "__main__":
    cli()
