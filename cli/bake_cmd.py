"""``meshbake bake HIGH LOW -o OUT`` (or ``meshbake bake HIGH -o OUT --decimate N``)."""

from __future__ import annotations

from .common import add_common, info, show_progress

CAGE_HELP = ("cage mesh (same topology as LOW): rays start on it and run toward LOW; auto: LOW pushed out along its "
             "averaged normals just past the high, written as {stem}_cage.obj (default: none)")


def add_bake_options(p) -> None:
    """The bake options, one flag per declared option (meshbake.baking.options), plus --cage;
    also the defaults of ``meshbake batch``. Builds no numpy: only the declarations are read."""
    from meshbake.baking.options import OPTIONS

    groups = {}
    for o in OPTIONS.values():
        target = p
        if o.exclusive is not None:
            if o.exclusive not in groups:
                groups[o.exclusive] = p.add_mutually_exclusive_group()
            target = groups[o.exclusive]
        target.add_argument(o.flag, **o.argparse_kwargs())
        if o.name == "ray_distance":  # where rays start: along the normals, or on a cage
            target.add_argument("--cage", default=None, metavar="CAGE", help=CAGE_HELP)


def bake_kwargs(args) -> dict:
    """The keyword arguments of ``meshbake.bake`` from parsed flags: every declared option there is."""
    from meshbake.baking.options import OPTIONS

    return {name: getattr(args, name) for name in OPTIONS if hasattr(args, name)}


def add_parser(sub) -> None:
    from meshbake.maps.catalogue import HELP

    p = sub.add_parser("bake", help="bake maps from HIGH onto LOW",
                       description=f"Bake maps ({', '.join(m.replace('_', '-') for m in HELP)}) from HIGH onto "
                                   "LOW by casting rays with Embree; see --maps.")
    p.add_argument("high", metavar="HIGH", help="high-poly mesh (OBJ, PLY, STL, OFF, glTF, GLB)")
    p.add_argument("low", metavar="LOW", nargs="?", default=None,
                   help="low-poly mesh; UVs are kept, or made with xatlas (omit it with --decimate)")
    p.add_argument("--high", dest="more_high", action="append", default=[], metavar="FILE",
                   help="another high-poly file whose parts join HIGH's (repeatable; see --match; default: none)")
    p.add_argument("-o", "--out", required=True, metavar="OUT", help="output folder")
    p.add_argument("--decimate", type=int, default=None, metavar="N",
                   help="no LOW: decimate HIGH to N triangles, unwrap it with xatlas and bake onto it; "
                        "the low is written as STEM_low.obj beside the maps (default: none, LOW is given)")
    add_bake_options(p)
    add_common(p)
    p.set_defaults(run=run)


def check_paths(args, stem: str) -> None:
    """Before any work: -o is a folder, and no output would overwrite an input."""
    from meshbake.baking.options import normalise_maps
    from meshbake.baking.output import output_files
    from meshbake.core.paths import check_output_folder, check_outputs

    check_output_folder(args.out)
    check_outputs(output_files(args.out, stem, normalise_maps(args.maps), args.format, args.qa,
                               args.compress).values(),
                  [args.high, *args.more_high, args.low, args.cage])


def run(args) -> int:
    from meshbake import bake
    from meshbake.baking.output import stem_of
    from meshbake.core.errors import UsageError

    if (args.low is None) == (args.decimate is None):
        raise UsageError("bake: give LOW or --decimate N (exactly one)")
    stem = stem_of(args.low) if args.low else stem_of(args.high, "_high")
    check_paths(args, stem)
    high = [args.high, *args.more_high] if args.more_high else args.high
    result = bake(high, args.low, cage=args.cage, progress=show_progress(args), decimate=args.decimate,
                  **bake_kwargs(args))
    files = result.save(args.out, stem=stem)
    r = result.report
    for w in r["warnings"]:
        info(args, f"warning: {w}")
    info(args, f"baked {r['samples']} samples, {100 * r['hit_fraction']:.2f}% hit, coverage "
               f"{100 * r['coverage']:.1f}%, ray distance {r['ray_distance']:.4g} ({r['ray_distance_source']}), "
               f"{r['settings']['tangents']} tangents, {r['timings_s']['total']:.2f} s")
    for name, path in files.items():
        info(args, f"  {name}: {path}")
    return 0
