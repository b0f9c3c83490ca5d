"""What the bake QA costs: a bake with and without ``qa=True``, and the preview frames it draws.

    python benchmarks/bench_qa.py [--size 512] [--samples 4]

A bumpy sphere (20k faces) baked onto an icosphere(2) (normal map). Prints the wall seconds of
the bake without qa (its cheap per-texel figures are always computed), with qa (6 views rendered
at 128 x 128 plus the sheet), the QA stage alone and the number of preview frames drawn (at most
2 per view: one of the high, one of the low).
"""

import argparse
import json
import time

import numpy as np
import trimesh


def bumpy_sphere(subdivisions=5, amp=0.03):
    s = trimesh.creation.icosphere(subdivisions=subdivisions)
    d = np.asarray(s.vertices)
    r = 1 + amp * np.sin(4 * d[:, 0]) * np.sin(4 * d[:, 1] + 1) * np.sin(4 * d[:, 2] + 2)
    return trimesh.Trimesh(d * r[:, None], s.faces, process=False)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--samples", type=int, default=4)
    args = ap.parse_args()
    import meshbake
    from meshbake.preview import renderer

    high = bumpy_sphere()
    ico = trimesh.creation.icosphere(subdivisions=2)
    low = trimesh.Trimesh(ico.vertices, ico.faces, process=False)
    low = meshbake.unwrap(low)
    kw = dict(size=args.size, samples=args.samples, maps=("normal",), unwrap="never")
    meshbake.bake(high, low, **kw)  # warm up (imports, Embree)
    frames = 0
    draw = renderer.Renderer.frame

    def counted(self, *a, **k):
        nonlocal frames
        frames += 1
        return draw(self, *a, **k)

    renderer.Renderer.frame = counted
    out = {}
    for qa in (False, True):
        t = time.perf_counter()
        r = meshbake.bake(high, low, qa=qa, **kw)
        out[f"qa={qa}"] = round(time.perf_counter() - t, 3)
    out["qa_stage_s"] = r.report["timings_s"].get("qa")
    out["preview_frames"] = frames
    out["views"] = len(r.report["qa"].get("rendered_error", {}))
    print(json.dumps(out))


if __name__ == "__main__":
    main()
