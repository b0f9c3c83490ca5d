"""``meshbake displace MESH --height HEIGHT -o OUT``."""

from __future__ import annotations

from .common import add_common, info, mesh_output


def add_parser(sub) -> None:
    p = sub.add_parser("displace", help="subdivide a mesh and displace it by a height map",
                       description="Subdivide MESH, then move each vertex along its smooth normal by the height "
                                   "sampled bilinearly at its UV. 'midpoint' keeps the original facets, which is "
                                   "what a height baked from those facets measures; 'loop' smooths and shrinks "
                                   "the surface, so a height baked from the unsubdivided mesh does not close "
                                   "the loop with it.")
    p.add_argument("mesh", metavar="MESH", help="mesh with UVs")
    p.add_argument("--height", required=True, metavar="HEIGHT",
                   help="height map (PNG, 8 or 16 bit); UDIM tiles as NAME.<UDIM>.png or NAME.1001.png")
    p.add_argument("-o", "--out", required=True, metavar="OUT", help="output mesh: .obj, .ply or .glb")
    p.add_argument("--scale", type=float, default=None,
                   help="distance = (value - midlevel) * scale (default 1; a baked map's own range when it has one)")
    p.add_argument("--midlevel", type=float, default=None, help="value that does not move (default 0.5)")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--subdivisions", type=int, default=None, metavar="K", help="subdivision levels")
    group.add_argument("--max-edge-length", type=float, default=None, metavar="L",
                       help="subdivide until no edge is longer than L")
    p.add_argument("--scheme", choices=("midpoint", "loop"), default="midpoint")
    add_common(p)
    p.set_defaults(run=run)


def run(args) -> int:
    import time

    from meshbake.height.displacement import displace
    from meshbake.io.export import write_mesh

    out = mesh_output(args.out, [args.mesh, args.height])  # before the work, not after it
    t0 = time.perf_counter()
    notes = []
    mesh = displace(args.mesh, args.height, scale=args.scale, midlevel=args.midlevel,
                    subdivisions=args.subdivisions, max_edge_length=args.max_edge_length, scheme=args.scheme,
                    notes=notes)
    for n in notes:
        info(args, f"warning: {n}")
    write_mesh(out, mesh)
    info(args, f"wrote {out}: {len(mesh.faces):,} triangles in {time.perf_counter() - t0:.2f} s")
    return 0
