"""``meshbake report OUT``: argument parsing only; ``meshbake.report`` writes the pages."""

from __future__ import annotations

from .common import add_common, info


def add_parser(sub) -> None:
    p = sub.add_parser("report", help="write OUT/index.html, a static HTML report of the bakes or batch in OUT",
                       description="Write OUT/index.html: a static page that works opened from the file system "
                                   "(no server, offline). A bake: every map as a zoomable thumbnail with its range "
                                   "and bit depth, the report's and QA figures, and a 3D view (three.js, vendored) "
                                   "of the low with its maps beside the high. A batch (OUT/batch_report.json): one "
                                   "sortable row per asset, failed and flagged first, linking to its page. The "
                                   "same as --report html on bake and batch.")
    p.add_argument("out", metavar="OUT", help="output folder of meshbake bake or meshbake batch")
    p.add_argument("--high-limit", type=int, default=None, metavar="N",
                   help="faces of the high shown in the 3D view; a larger high is decimated to N (default 200000)")
    add_common(p)
    p.set_defaults(run=run)


def write_report(args, out) -> None:
    """``meshbake.report(out)`` and the line that says where it is (also for bake/batch --report html)."""
    from meshbake import report

    index = report(out, getattr(args, "high_limit", None))
    info(args, f"report: {index}")


def run(args) -> int:
    write_report(args, args.out)
    return 0
