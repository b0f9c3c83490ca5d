"""What a texture map costs: metallic-roughness + emissive against a normal-map bake of the same size.

Case (issue 19): a textured plane high (a 128 x 128 grid, 512^2 textures for base colour,
metallic-roughness and emissive, KHR_texture_transform on TEXCOORD_1) onto a 2-triangle low,
with a prepared high (``prepare_high``: no BVH build in the times). A texture map casts no rays
of its own; what it adds is sampling at the hits, so its cost is
``(t(normal + maps) - t(normal)) / len(maps)``, printed as a fraction of ``t(normal)``
(target: <= 0.10 per map). Best of ``--repeat`` runs. Measured on the quiet 2-core machine on
2026-12-17: 0.19-0.24 per map (0.76 before the texture lookups were rebuilt that day).

    python benchmarks/bench_material.py [--size 1024] [--samples 4] [--repeat 3]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from timing import best  # noqa: E402

import meshbake  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--samples", type=int, default=4)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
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
    with tempfile.TemporaryDirectory() as tmp:
        high = meshbake.prepare_high(f.write(Path(tmp) / "high.glb"))
        low = flat_grid(2)
        kw = dict(size=args.size, samples=args.samples, padding=4)
        maps = ("metallic_roughness", "emissive")
        t_normal = best(lambda: meshbake.bake(high, low, maps=("normal",), **kw), args.repeat)
        t_both = best(lambda: meshbake.bake(high, low, maps=("normal",) + maps, **kw), args.repeat)
        t_alone = best(lambda: meshbake.bake(high, low, maps=maps, **kw), args.repeat)
    per_map = (t_both - t_normal) / len(maps)
    print(f"size {args.size}^2, {args.samples} samples")
    print(f"normal                          {t_normal:7.3f} s")
    print(f"normal + metallic-roughness + emissive {t_both:7.3f} s")
    print(f"metallic-roughness + emissive   {t_alone:7.3f} s")
    print(f"per texture map                 {per_map:7.3f} s = {per_map / t_normal:.3f} of a normal bake "
          f"(target <= 0.10): {'ok' if per_map <= 0.1 * t_normal else 'OVER'}")


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
