"""``meshbake preview MESH [--normal-map PNG] [--height-map PNG] [--mode M] (-o PNG | --window)``.

Needs the ``preview`` extra (moderngl, glcontext; glfw for ``--window``): without it, one line naming it.
"""

from __future__ import annotations

import argparse
import math

from meshbake.core.errors import UsageError

from .common import add_common, info

MODES = ("phong", "bump", "normal", "parallax", "pom", "displacement", "compare")  # = meshbake.preview.MODES


def vector(text: str):
    """"X,Y,Z" -> three floats (argparse turns the error into a one-line usage error)."""
    try:
        v = [float(p) for p in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y,Z numbers, got {text!r}") from None
    if not all(math.isfinite(x) and abs(x) <= 1e12 for x in v):
        raise argparse.ArgumentTypeError(f"expected finite X,Y,Z numbers, got {text!r}")
    if len(v) != 3:
        raise argparse.ArgumentTypeError(f"expected three numbers X,Y,Z, got {text!r}")
    return tuple(v)


def add_parser(sub) -> None:
    p = sub.add_parser("preview", help="render a mesh with its baked maps (OpenGL; the preview extra)",
                       description="Render MESH with a normal and/or height map using real OpenGL: "
                                   "headless to a PNG (-o, through EGL; no display needed) or in a "
                                   "window (--window: drag to orbit, scroll to zoom, keys 1-6 switch modes).")
    p.add_argument("mesh", metavar="MESH", help="mesh (OBJ, PLY, glTF, GLB; a GLB's TANGENT and embedded "
                                                "normal texture are used)")
    p.add_argument("--normal-map", metavar="PNG", help="tangent-space normal map (OpenGL convention, green = +B; "
                                                        "default: a GLB's normalTexture, else none)")
    p.add_argument("--height-map", metavar="PNG",
                   help="height map; its meshbake:height_min/max give the physical depth (default: none)")
    p.add_argument("--ao-map", metavar="PNG", help="ambient occlusion map (red/grey, 1 = open), multiplies the "
                                                   "ambient light (default: a GLB's occlusionTexture)")
    p.add_argument("--albedo", metavar="PNG|checker", help="colour texture, or 'checker' for a UV checker "
                                                           "(default: plain light grey)")
    p.add_argument("--mode", choices=MODES, default=None,
                   help="technique (default: normal with a normal map, bump with only a height map, else phong)")
    p.add_argument("-o", "--out", metavar="PNG", help="render one frame headless to this PNG (no default: give "
                                                       "-o or --window)")
    p.add_argument("--window", action="store_true", help="open an interactive window (needs glfw and a display)")
    p.add_argument("--size", default="960x720", metavar="WxH", help="image size: N or WxH (default 960x720)")
    p.add_argument("--eye", type=vector, metavar="X,Y,Z", help="camera position (default: frames the mesh)")
    p.add_argument("--target", type=vector, metavar="X,Y,Z", help="point looked at (default: the mesh's centre)")
    p.add_argument("--up", type=vector, metavar="X,Y,Z",
                   help="up vector (default +Y; +Z when looking within 10 degrees of the Y axis)")
    p.add_argument("--light", type=vector, metavar="X,Y,Z",
                   help="direction from the surface toward the (directional) light (default: from the upper left, "
                        "on the camera's side)")
    p.add_argument("--height-scale", type=float, metavar="S",
                   help="object units per unit of height value (default: the map's max - min, else "
                        "Welsh's 0.04 in texture units)")
    p.add_argument("--tangents", choices=("mikktspace", "lengyel"), default=None,
                   help="recompute tangents this way, ignoring a GLB's TANGENT as Blender, Unity and Unreal do "
                        "(default: the GLB's TANGENT when it has one, else mikktspace)")
    add_common(p)
    p.set_defaults(run=run)


def run(args) -> int:
    import time

    from meshbake.core import validate
    from meshbake.core.paths import check_outputs
    from meshbake.core.validate import parse_size
    from meshbake.preview.renderer import check_installed
    if args.out is None and not args.window:
        raise UsageError("give -o FILE.png to render headless, or --window")
    if args.out is not None and args.window:
        raise UsageError("give either -o or --window, not both")
    check_installed()  # before any work: without the preview extra, one line naming it
    size = parse_size(args.size)
    if args.height_scale is not None:
        validate.number("--height-scale", args.height_scale, -validate.LIMIT, validate.LIMIT)
    if args.out is not None:
        if not str(args.out).lower().endswith(".png"):
            raise UsageError(f"{args.out}: output must be a .png file")
        check_outputs([args.out], [args.mesh, args.normal_map, args.height_map, args.albedo])
    kwargs = dict(mode=args.mode, normal_map=args.normal_map, height_map=args.height_map, albedo=args.albedo,
                  eye=args.eye, target=args.target, up=args.up, light=args.light, height_scale=args.height_scale,
                  ao_map=args.ao_map, tangents=args.tangents)
    if args.window:
        from meshbake.preview.window import run_window

        run_window(args.mesh, size=size, **kwargs)
        return 0
    from meshbake.io.png import write_png
    from meshbake.preview import render

    t0 = time.perf_counter()
    image = render(args.mesh, size=size, **kwargs)
    write_png(args.out, image)
    info(args, f"wrote {args.out}: {size[0]}x{size[1]} in {time.perf_counter() - t0:.2f} s")
    return 0
