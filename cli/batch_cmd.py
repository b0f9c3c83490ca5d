"""``meshbake batch ASSETS -o OUT``: argument parsing only; ``meshbake.batch`` does the work.

Every ``bake`` option is accepted as a default for all assets. Those options
are added with ``default=SUPPRESS``, so only the flags the user actually gave
reach ``meshbake.batch.plan(options=...)`` and override meshbake.toml keys;
an option not given keeps whatever the TOML files (or the bake defaults) say.
"""

from __future__ import annotations

import argparse

from meshbake.core.errors import UsageError

from .bake_cmd import add_bake_options, bake_kwargs
from .common import add_common


class _GivenOnly:
    """A parser (or group) whose added arguments have no default: absent flags stay absent."""

    def __init__(self, target):
        self._target = target

    def add_argument(self, *args, **kw):
        kw["default"] = argparse.SUPPRESS
        if "--cage" in args:  # cages are per asset (NAME_cage.EXT); given anyway, plan() says so
            kw["help"] = argparse.SUPPRESS
        return self._target.add_argument(*args, **kw)

    def add_mutually_exclusive_group(self, **kw):
        return _GivenOnly(self._target.add_mutually_exclusive_group(**kw))

    def add_argument_group(self, *args, **kw):
        return _GivenOnly(self._target.add_argument_group(*args, **kw))


def given_bake_options(args) -> dict:
    """The bake options given on the command line (absent flags are not in ``args``)."""
    given = bake_kwargs(args)
    if hasattr(args, "cage"):  # refused by plan(): cages are per asset
        given["cage"] = args.cage
    return given


def add_parser(sub) -> None:
    p = sub.add_parser(
        "batch", help="bake every NAME_high / NAME_low pair under a folder, incrementally",
        description="Bake every NAME_high.EXT / NAME_low.EXT pair (NAME_cage.EXT used as the cage) anywhere under "
                    "ASSETS into the same folders under OUT, each asset in its own process. Bake options come "
                    "from meshbake.toml files (ASSETS' root and subfolders, the nearer winning); the bake "
                    "options below override them for all assets. Assets whose inputs and settings did not "
                    "change since their last successful bake are skipped. Exit code 1 if any asset failed.")
    p.add_argument("assets", metavar="ASSETS", help="folder of assets (searched recursively)")
    p.add_argument("-o", "--out", required=True, metavar="OUT", help="output folder (mirrors ASSETS' tree)")
    p.add_argument("--config", metavar="TOML", default=None,
                   help="settings file used instead of ASSETS/meshbake.toml (subfolder files still apply; default: "
                        "ASSETS/meshbake.toml)")
    p.add_argument("--jobs", "-j", type=int, default=None, metavar="N",
                   help="assets baked at once (default: all cores; each bake gets cores / N threads)")
    p.add_argument("--executor", choices=("local", "dask"), default=None,
                   help="local worker processes (default) or tasks on a Dask distributed cluster")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="Dask scheduler, e.g. tcp://farm01:8786 (default with --executor dask: a local cluster "
                        "of --jobs workers)")
    p.add_argument("--force", action="store_true", help="bake every asset, changed or not")
    p.add_argument("--dry-run", action="store_true", help="list what would be baked and why; write nothing")
    for role in ("high", "low", "cage"):
        p.add_argument(f"--{role}-pattern", default=None, metavar="PATTERN",
                       help=f"file stem of a {role} mesh, '*' = asset name (default '*_{role}')")
    add_bake_options(_GivenOnly(p.add_argument_group(
        "bake options", "each overrides the meshbake.toml key of the same name for every asset; the default "
                        "shown is the value when neither sets it")))
    add_common(p)
    p.set_defaults(run=run)


def run(args) -> int:
    from meshbake import batch
    from meshbake.batch.report import REPORT_NAME, plan_table, summary_table

    if args.jobs is not None and args.jobs < 1:
        raise UsageError("--jobs must be >= 1")
    executor = args.executor or ("dask" if args.scheduler else "local")
    patterns = {role: getattr(args, f"{role}_pattern") for role in ("high", "low", "cage")
                if getattr(args, f"{role}_pattern") is not None}
    jobs = batch.plan(args.assets, args.out, config=args.config, options=given_bake_options(args),
                      patterns=patterns, force=args.force)
    if args.dry_run:
        print(plan_table(jobs))
        return 0
    report = batch.run(jobs, executor=executor, workers=args.jobs, scheduler=args.scheduler,
                       progress=not args.quiet)
    if not args.quiet:
        print(summary_table(report))
        print(f"report: {jobs.out / REPORT_NAME}")
    if any(j.settings.get("report") == "html" for j in jobs):  # --report html, or report = "html" in a TOML
        from .report_cmd import write_report

        write_report(args, jobs.out)
    return 1 if report["counts"]["failed"] else 0
