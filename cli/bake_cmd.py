"""``meshbake bake HIGH LOW -o OUT`` (or ``meshbake bake HIGH -o OUT --decimate N``)."""

from __future__ import annotations

from .common import add_common, info, show_progress


def add_bake_options(p) -> None:
    """The bake options, also the defaults of ``meshbake batch``."""
    p.add_argument("--size", default="1024", help="map size: N or WxH (default 1024)")
    p.add_argument("--samples", type=int, default=4, choices=(1, 4, 9, 16),
                   help="stratified samples per texel, averaged (default 4; 1 = texel centre)")
    from meshbake.maps import MAPS, OPTIONS

    p.add_argument("--maps", default="normal,object-normal",
                   help="comma list of: " + "; ".join(f"{m.cli_name} ({m.help})" for m in MAPS.values())
                        + " (default normal,object-normal)")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--ray-distance", type=float, default=None, metavar="D",
                       help="rays start D outside the low along its normal and run 2D inward "
                            "(default: auto, from how far apart the meshes are)")
    group.add_argument("--cage", default=None, metavar="CAGE",
                       help="cage mesh (same topology as LOW): rays start on it and run toward LOW")
    p.add_argument("--padding", type=int, default=16, help="texels of edge padding around charts (default 16)")
    p.add_argument("--normal-convention", choices=("opengl", "directx"), default="opengl",
                   help="green = +bitangent (opengl, default) or -bitangent (directx)")
    p.add_argument("--bit-depth", type=int, choices=(8, 16), default=8, help="normal map bit depth (default 8)")
    p.add_argument("--unwrap", choices=("auto", "always", "never"), default="auto",
                   help="UV-unwrap LOW with xatlas: auto (when it has no UVs, default), always, never")
    p.add_argument("--ray-normals", choices=("averaged", "mesh"), default="averaged",
                   help="ray directions: normals averaged over vertices sharing a position (default) or as is")
    p.add_argument("--tangents", choices=("mikktspace", "lengyel"), default="mikktspace",
                   help="tangent frames the map is encoded in: mikktspace (default; what Blender, Unity and "
                        "Unreal recompute) or lengyel (meshbake's own, for viewers that read the GLB TANGENT)")
    p.add_argument("--keep-backfaces", action="store_true", help="accept hits on back faces of HIGH")
    p.add_argument("--threads", type=int, default=None, metavar="N", help="threads (default: all cores)")
    p.add_argument("--unwrap-timeout", type=float, default=300.0, metavar="S",
                   help="seconds xatlas may take to unwrap LOW before the bake fails (default 300)")
    p.add_argument("--match", choices=("auto", "by-name", "off", "fallback-all"), default="auto",
                   help="bake groups: a low part's rays hit only the high parts of its name, suffixes "
                        "_low/_high/_lp/_hp removed (by-name; fallback-all bakes unmatched parts against "
                        "the whole high); auto (default) = by-name when the names of both sides match")
    p.add_argument("--ao-occluders", choices=("all", "group"), default="all",
                   help="what ao and thickness rays meet: the whole high (default) or the sample's bake group")
    p.add_argument("--udim", choices=("auto", "on", "off"), default="auto",
                   help="UDIM tiles: one map set per tile the UVs touch, {stem}_normal.1001.png ... (auto, "
                        "default: when UVs are laid out as tiles: not glTF, each chart in one tile, no overlap "
                        "once wrapped; else one map, UVs wrapped); on: whenever UVs leave [0, 1]; off bakes "
                        "[0, 1] only")
    p.add_argument("--format", choices=("png", "exr"), default="png",
                   help="png (default) or exr: float maps as 32-bit OpenEXR with raw values (needs meshbake[exr])")
    for o in OPTIONS.values():  # the maps' own options; checked by the library
        p.add_argument(o.flag, type=o.kind, default=None, metavar=o.metavar, help=o.help)


def bake_kwargs(args) -> dict:
    from meshbake.maps import OPTIONS

    given = {name: getattr(args, name) for name in OPTIONS if getattr(args, name, None) is not None}
    return dict(size=args.size, samples=args.samples, maps=args.maps, ray_distance=args.ray_distance,
                cage=args.cage, padding=args.padding, normal_convention=args.normal_convention,
                bit_depth=args.bit_depth, unwrap=args.unwrap, threads=args.threads,
                ray_normals=args.ray_normals, keep_backfaces=args.keep_backfaces,
                unwrap_timeout=args.unwrap_timeout, tangents=args.tangents, match=args.match,
                ao_occluders=args.ao_occluders, udim=args.udim, format=args.format, **given)


def add_parser(sub) -> None:
    p = sub.add_parser("bake", help="bake maps from HIGH onto LOW",
                       description="Bake tangent-space / object-space normal maps and height maps from HIGH "
                                   "onto LOW by casting rays with Embree.")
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
    from meshbake.baking.output import output_files
    from meshbake.baking.settings import normalise_maps
    from meshbake.core.paths import check_output_folder, check_outputs

    check_output_folder(args.out)
    check_outputs(output_files(args.out, stem, normalise_maps(args.maps), args.format).values(),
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
    result = bake(high, args.low, progress=show_progress(args), decimate=args.decimate, **bake_kwargs(args))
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
