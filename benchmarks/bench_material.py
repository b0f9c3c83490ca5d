"""What a texture map costs: metallic-roughness + emissive against a normal-map bake of the same size.

Case (issue 19): a textured plane high (a 128 x 128 grid, 512^2 textures for base colour,
metallic-roughness and emissive, KHR_texture_transform on TEXCOORD_1) onto a 2-triangle low,
with a prepared high (``prepare_high``: no BVH build in the times). A texture map casts no rays
of its own; what it adds is sampling at the hits, so its cost is
``(t(normal + maps) - t(normal)) / len(maps)``, printed as a fraction of ``t(normal)``
(target: <= 0.10 per map): the median over interleaved pairs of runs, wall and CPU. The flat case
is the worst for the ratio: its rays are the cheapest a bake casts (a plane high, a 2-triangle low).
``--case spot``: a textured asset, the bundled Spot subdivided with base colour, metallic-roughness
and emissive textures on TEXCOORD_0 (``--texture-size``, 1024^2), baked back onto its low. ``--cli``:
the whole ``meshbake bake`` process instead (each texture read and each PNG written included), wall and
CPU of the processes. Figures: docs/benchmarks.md.

    python benchmarks/bench_material.py [--case plane|spot] [--texture-size 1024] [--cli] [--size 1024]
                                        [--samples 4] [--repeat 3] [--pairs 6]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from timing import added_cost, best  # noqa: E402

import meshbake  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", choices=("plane", "spot"), default="plane")
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--samples", type=int, default=4)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--pairs", type=int, default=6, help="interleaved (normal, normal + maps) pairs")
    ap.add_argument("--texture-size", type=int, default=1024, help="the spot case's textures")
    ap.add_argument("--cli", action="store_true", help="time whole meshbake bake processes")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        high, low, maps = (_plane(Path(tmp)) if args.case == "plane" else _spot(Path(tmp), args.texture_size))
        if args.cli:
            return _cli(high, low, maps, args, Path(tmp))
        high = meshbake.prepare_high(high)
        kw = dict(size=args.size, samples=args.samples, padding=4)
        t_alone = best(lambda: meshbake.bake(high, low, maps=maps, **kw), args.repeat)
        cost = added_cost(lambda: meshbake.bake(high, low, maps=("normal",), **kw),
                          lambda: meshbake.bake(high, low, maps=("normal",) + maps, **kw), args.pairs)
    print(f"{args.case}: {args.size}^2, {args.samples} samples, {args.pairs} interleaved pairs (medians)")
    print(f"normal                          {cost['base_wall']:7.3f} s wall, {cost['base_cpu']:7.3f} s CPU")
    print(f"{' + '.join(maps):31} {t_alone:7.3f} s wall (best of {args.repeat}, no normal map)")
    for kind in ("wall", "cpu"):
        per_map, whole = cost[f"added_{kind}"] / len(maps), cost[f"base_{kind}"]
        print(f"per texture map, {kind:4}          {per_map:7.3f} s = {per_map / whole:.3f} of a normal bake "
              f"(target <= 0.10): {'ok' if per_map <= 0.1 * whole else 'OVER'}")


def _plane(tmp):
    """The flat case: a textured 128 x 128 grid onto a 2-triangle low (the cheapest rays a bake casts)."""
    from analytic import flat_grid
    from test_gltf_interop import Gltf, grid
    from test_material_maps import BC_KHR, MR_KHR, bc, em, khr, mr, png_of, uv0, uv1

    f = Gltf()
    m = f.material("painted", texture=f.texture(png_of(bc, 512)), info=khr(BC_KHR))
    f.doc["materials"][m]["pbrMetallicRoughness"]["metallicRoughnessTexture"] = {
        "index": f.texture(png_of(mr, 512)), **khr(MR_KHR)}
    f.doc["materials"][m].update(emissiveFactor=[1, 1, 1], emissiveTexture={"index": f.texture(png_of(em, 512))})
    v, faces = grid(0.0, 1.0, 129)
    f.mesh("plane", v, faces, m, TEXCOORD_0=uv0(v), TEXCOORD_1=uv1(v))
    return f.write(tmp / "high.glb"), flat_grid(2), ("metallic_roughness", "emissive")


def _cli(high, low, maps, args, tmp):
    """The whole ``meshbake bake`` process: normal against normal + the texture maps, interleaved pairs."""
    import subprocess

    if not isinstance(low, (str, Path)):
        low.export(tmp / "low.obj")
        low = tmp / "low.obj"

    def process(names):
        def run():
            subprocess.run([sys.executable, "-c", "from meshbake_cli.main import cli; cli()", "bake", str(high),
                            str(low), "-o", str(tmp / "out"), "--maps", ",".join(names), "--size", str(args.size),
                            "--samples", str(args.samples), "--quiet"], check=True)
        return run

    cost = added_cost(process(["normal"]), process(["normal"] + [m.replace("_", "-") for m in maps]), args.pairs)
    per_map, whole = cost["added_wall"] / len(maps), cost["base_wall"]
    print(f"{args.case}: {args.size}^2, {args.samples} samples, {args.texture_size}^2 textures, whole processes, "
          f"{args.pairs} interleaved pairs (medians)")
    print(f"normal                          {whole:7.3f} s wall")
    print(f"per texture map, wall           {per_map:7.3f} s = {per_map / whole:.3f} of a normal bake "
          f"(target <= 0.10): {'ok' if per_map <= 0.1 * whole else 'OVER'}")


def _spot(tmp, texture_size=1024):
    """A textured asset: the bundled Spot low, subdivided twice (93,696 triangles, its UVs kept) with
    ``texture_size``^2 base colour, metallic-roughness and emissive textures on TEXCOORD_0, baked back onto
    the low."""
    import trimesh
    from PIL import Image
    from test_material_maps import bc, em, mr

    spot = trimesh.load(Path(__file__).resolve().parents[1] / "data" / "spot_low.obj", process=False)
    v, f, uv = spot.vertices, spot.faces, spot.visual.uv
    for _ in range(2):
        v, f, attr = trimesh.remesh.subdivide(v, f, vertex_attributes={"uv": uv})
        uv = attr["uv"]
    s = (np.arange(texture_size) + 0.5) / texture_size
    S, T = np.meshgrid(s * 7, s * 5)  # a few periods over the atlas
    img = {k: Image.fromarray(np.uint8(np.rint(np.clip(fn(S, T), 0, 1) * 255))) for k, fn in
           (("baseColorTexture", bc), ("metallicRoughnessTexture", mr), ("emissiveTexture", em))}
    material = trimesh.visual.material.PBRMaterial(emissiveFactor=[1, 1, 1], **img)
    high = trimesh.Trimesh(v, f, visual=trimesh.visual.TextureVisuals(uv=uv, material=material), process=False)
    high.export(tmp / "spot_textured.glb")
    return tmp / "spot_textured.glb", spot, ("base_color", "metallic_roughness", "emissive")

if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
