"""Headless preview speed: one 1024x1024 frame of a ~1M-triangle mesh in Mesa's llvmpipe.

    python benchmarks/bench_preview.py [--size 1024] [--grid 708] [--modes phong,normal,pom]

The mesh is a wavy grid of ``grid`` x ``grid`` vertices (708 -> 999,698 triangles) with UVs, a
256x256 height map and the normal map height_to_normal makes from it. Prints, per mode, the
time of the first frame (including the buffer and texture upload, as ``render`` does every
call) and the best of 3 frames drawn again with the scene already on the GPU, and the GL
renderer string.
"""

import argparse
import json
import time

import numpy as np
import trimesh


def wavy_grid(n):
    t = np.linspace(0.0, 1.0, n)
    X, Y = np.meshgrid(t, t)
    Z = 0.03 * np.sin(6 * X) * np.cos(5 * Y)
    V = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    i = np.arange(n * n).reshape(n, n)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, 1:].ravel(), i[1:, :-1].ravel()
    F = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    m = trimesh.Trimesh(V, F, process=False, visual=trimesh.visual.TextureVisuals(uv=V[:, :2].copy()))
    _ = m.vertex_normals  # computed once here, not inside the timing
    return m


def main():
    import meshbake
    from meshbake.preview import renderer
    from meshbake.preview.camera import default_camera, default_light
    from meshbake.preview.scene import prepare

    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--grid", type=int, default=708)
    ap.add_argument("--modes", default="phong,normal,pom")
    args = ap.parse_args()
    mesh = wavy_grid(args.grid)
    y, x = np.mgrid[0:256, 0:256] / 256.0
    height = 0.5 + 0.5 * np.sin(20 * x) * np.cos(17 * y)
    normal = meshbake.height_to_normal(height, strength=0.02 * 256 / 2) * 0.5 + 0.5
    t0 = time.perf_counter()
    scene = prepare(mesh, normal_map=normal, height_map=height, height_range=(-0.01, 0.01))
    prepare_s = time.perf_counter() - t0
    camera = default_camera(scene.center, scene.radius)
    light = default_light(camera)
    ctx = renderer.get_context()
    r = renderer.renderer_for(ctx)
    size = (args.size, args.size)
    out = {"triangles": len(mesh.faces), "size": f"{args.size}x{args.size}",
           "renderer": ctx.info.get("GL_RENDERER"), "prepare_s": round(prepare_s, 3)}
    for mode in args.modes.split(","):
        r.program(mode)  # shader compile is once per process, not per frame
        t0 = time.perf_counter()
        gpu = renderer.GpuScene(ctx, scene)
        r.frame(gpu, mode, camera, light, size)
        first = time.perf_counter() - t0
        again = []
        for _ in range(3):
            t0 = time.perf_counter()
            r.frame(gpu, mode, camera, light, size)
            again.append(time.perf_counter() - t0)
        gpu.release()
        out[mode] = {"first_frame_s": round(first, 3), "frame_s": round(min(again), 3)}
    t0 = time.perf_counter()
    meshbake.preview.render(mesh, mode="phong", size=size)
    out["render_call_phong_s"] = round(time.perf_counter() - t0, 3)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
