"""``meshbake decimate MESH -o LOW (--faces N | --ratio R)``."""

from __future__ import annotations

from .common import add_common, info, mesh_output


def add_parser(sub) -> None:
    p = sub.add_parser("decimate", help="reduce a mesh to fewer triangles (quadric edge collapse)",
                       description="Decimate MESH by quadric edge collapse. Vertices sharing a position are "
                                   "welded first, UVs are dropped (unwrap the result again) and normals come out "
                                   "smooth. A watertight, manifold mesh stays watertight and manifold, with the "
                                   "same genus.")
    p.add_argument("mesh", metavar="MESH", help="input mesh (OBJ, PLY, STL, OFF, glTF, GLB)")
    p.add_argument("-o", "--out", required=True, metavar="LOW", help="output mesh: .obj, .ply or .glb")
    target = p.add_mutually_exclusive_group(required=True)
    target.add_argument("--faces", type=int, metavar="N", help="target triangle count (4 to the input's count; this or --ratio is required)")
    target.add_argument("--ratio", type=float, metavar="R", help="fraction of the triangles to keep, in (0, 1) (this or --faces is required)")
    p.add_argument("--decimator", choices=("fast", "meshlab"), default="fast",
                   help="fast: fast-simplification (MIT, default); meshlab: pymeshlab (GPL-3.0, "
                        "pip install \"meshbake[meshlab]\")")
    p.add_argument("--keep-boundary", action="store_true", help="do not move the vertices of open borders")
    p.add_argument("--keep-topology", action="store_true",
                   help="keep components, genus and border loops of any mesh (always kept for closed ones)")
    add_common(p)
    p.set_defaults(run=run)


def run(args) -> int:
    from meshbake.io.export import write_mesh
    from meshbake.remesh.decimate import decimate

    out = mesh_output(args.out, [args.mesh])
    low = decimate(args.mesh, faces=args.faces, ratio=args.ratio, decimator=args.decimator,
                   keep_boundary=args.keep_boundary, keep_topology=args.keep_topology)
    write_mesh(out, low)
    d = low.metadata["decimate"]
    for w in d.get("warnings", []):
        info(args, f"warning: {w}")
    info(args, f"wrote {out}: {d['faces_in']:,} -> {d['faces_out']:,} triangles ({d['decimator']}, "
               f"{d['topology_out']}) in {d['seconds']:.2f} s")
    return 0
