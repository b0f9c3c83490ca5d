"""``meshbake height2normal`` and ``meshbake normal2height``."""

from __future__ import annotations

from meshbake.core.errors import InputError, UsageError

from .common import add_common, info

CONVENTION = "green = +bitangent (opengl, default) or -bitangent (directx)"  # as bake's --normal-convention


def add_parser(sub) -> None:
    p = sub.add_parser("height2normal", help="derive a tangent-space normal map from a height map",
                       description="Central differences n = normalize(-a dH/di, -a dH/dj, 1) (j up). For a map "
                                   "spanning one object unit whose [0, 1] is a height range R, a = R * width / 2.")
    p.add_argument("height", metavar="HEIGHT", help="height map (8- or 16-bit grayscale; colour is converted)")
    p.add_argument("-o", "--out", required=True, metavar="NORMAL", help="output normal map PNG")
    p.add_argument("--strength", type=float, default=1.0, help="a in the formula (default 1)")
    p.add_argument("--filter", choices=("central", "sobel", "scharr"), default="central",
                   help="derivative filter: central differences (default), sobel or scharr (smoother)")
    p.add_argument("--wrap", action="store_true", help="tileable map: differences wrap around the edges")
    p.add_argument("--normal-convention", choices=("opengl", "directx"), default="opengl", help=CONVENTION)
    p.add_argument("--bit-depth", type=int, choices=(8, 16), default=8, help="normal map bit depth (default 8)")
    add_common(p)
    p.set_defaults(run=run_height2normal)

    q = sub.add_parser("normal2height", help="integrate a normal map back to a height map (least squares)",
                       description="Frankot-Chellappa integration with the central difference's transfer "
                                   "function; the output is normalised to [0, 1] (16-bit) with its range in "
                                   "the PNG text chunks, in units of the map's texels.")
    q.add_argument("normal", metavar="NORMAL", help="tangent-space normal map")
    q.add_argument("-o", "--out", required=True, metavar="HEIGHT", help="output height map PNG (16-bit)")
    q.add_argument("--wrap", action="store_true", help="tileable map")
    q.add_argument("--normal-convention", choices=("opengl", "directx"), default="opengl", help=CONVENTION)
    add_common(q)
    q.set_defaults(run=run_normal2height)


def _out_png(path, source):
    from meshbake.core.paths import check_outputs

    if not str(path).lower().endswith(".png"):
        raise UsageError(f"{path}: output must be a .png file")
    check_outputs([path], [source])


def run_height2normal(args) -> int:
    from meshbake.core import validate
    from meshbake.height.heightmap import height_to_normal, read_height_map
    from meshbake.io.png import write_png
    from meshbake.mesh.encode import vectors_to_rgb

    _out_png(args.out, args.height)
    validate.number("--strength", args.strength, -validate.LIMIT, validate.LIMIT)
    img, _, notes = read_height_map(args.height)
    if min(img.shape) < 2:
        raise InputError(f"{args.height}: a height map needs at least 2 x 2 texels to differentiate, "
                         f"got {img.shape[1]} x {img.shape[0]}")
    for note in notes:
        info(args, f"warning: {note}")
    n = height_to_normal(img, strength=args.strength, filter=args.filter, wrap=args.wrap,
                         convention=args.normal_convention)
    # height_to_normal already applied the convention; encode without flipping again.
    write_png(args.out, vectors_to_rgb(n, "opengl"), bit_depth=args.bit_depth)
    info(args, f"wrote {args.out} ({img.shape[1]}x{img.shape[0]})")
    return 0


def run_normal2height(args) -> int:
    from meshbake.baking.output import height_image
    from meshbake.height.heightmap import normal_to_height
    from meshbake.io.png import read_png, write_png
    from meshbake.mesh.encode import rgb_to_vectors

    _out_png(args.out, args.normal)
    rgb, _ = read_png(args.normal)
    if rgb.ndim != 3:
        raise UsageError(f"{args.normal}: a normal map needs RGB channels")
    h = normal_to_height(rgb_to_vectors(rgb, "opengl"), wrap=args.wrap, convention=args.normal_convention)
    lo, hi = float(h.min()), float(h.max())
    img, text = height_image(h, lo, hi)
    write_png(args.out, img, bit_depth=16, text=text)
    info(args, f"wrote {args.out} (height range {hi - lo:.4g} texel units)")
    return 0
