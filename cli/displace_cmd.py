"""``meshbake displace MESH --height-map PNG -o OUT``."""

from __future__ import annotations

import argparse

from .common import add_common, info, mesh_output


def add_parser(sub) -> None:
    p = sub.add_parser("displace", help="subdivide a mesh and displace it by a height map",
                       description="Subdivide MESH, then move each vertex along its smooth normal by the height "
                                   "sampled bilinearly at its UV. 'midpoint' keeps the original facets, which is "
                                   "what a height baked from those facets measures; 'loop' smooths and shrinks "
                                   "the surface, so a height baked from the unsubdivided mesh does not close "
                                   "the loop with it.")
    p.add_argument("mesh", metavar="MESH", help="mesh with UVs")
    p.add_argument("--height-map", metavar="PNG",
                   help="height map (PNG, 8 or 16 bit; required); UDIM tiles as NAME.<UDIM>.png or NAME.1001.png")
    p.add_argument("--height", dest="height_map", help=argparse.SUPPRESS)  # 0.2's name, as in preview now
    p.add_argument("-o", "--out", required=True, metavar="OUT", help="output mesh: .obj, .ply or .glb")
    p.add_argument("--scale", type=float, default=None,
                   help="distance = (value - midlevel) * scale (default 1; a baked map's own range when it has one)")
    p.add_argument("--midlevel", type=float, default=None, help="value that does not move (default 0.5)")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--subdivisions", type=int, default=None, metavar="K",
                       help="subdivision levels (default 0 unless --max-edge-length)")
    group.add_argument("--max-edge-length", type=float, default=None, metavar="L",
                       help="subdivide until no edge is longer than L (default: use --subdivisions)")
    p.add_argument("--scheme", choices=("midpoint", "loop"), default="midpoint",
                   help="midpoint keeps the facets (default), loop smooths them")
    add_common(p)
    p.set_defaults(run=run)


def run(args) -> int:
    import time

    from meshbake.core.errors import UsageError
    from meshbake.height.displacement import displace
    from meshbake.io.export import write_mesh

    if args.height_map is None:  # not argparse's required=True: the hidden --height may give it
        raise UsageError("displace: the following arguments are required: --height-map")
    out = mesh_output(args.out, [args.mesh, args.height_map])  # before the work, not after it
    t0 = time.perf_counter()
    notes = []
    mesh = displace(args.mesh, args.height_map, scale=args.scale, midlevel=args.midlevel,
                    subdivisions=args.subdivisions, max_edge_length=args.max_edge_length, scheme=args.scheme,
                    notes=notes)
    for n in notes:
        info(args, f"warning: {n}")
    write_mesh(out, mesh)
    info(args, f"wrote {out}: {len(mesh.faces):,} triangles in {time.perf_counter() - t0:.2f} s")
    return 0
