"""--compress bc speed: a 4096^2 set of normal + ORM + base colour, with full mip chains, against the
encoder alone.

Case (issue 21): synthetic maps shaped like a bake's (a bumpy normal map with fine detail, an ORM
with ao, roughness and metallic regions, a smooth base colour with grain), every texel valid (as
with ``--padding fill``). Timed:

- ``textures``: :func:`meshbake.baking.compressed.textures`, all the work ``--compress bc`` adds
  to a save (mip chains, renormalising, Toksvig with ``--toksvig``, quantising, encoding, DDS
  headers); target < 10 s at 4096^2;
  (the ao map, which the ORM needs, gets its BC4 file too);
- the floor: the encoder alone (:func:`meshbake.io.bc.compress_many`, the same process pool over
  all cores) on the same levels' RGBA bytes, prepared outside the timing.

Prints both and their ratio, as JSON with ``--json``.

Measured 2026-12-17 on the 2-core development machine while shared (load 7-10), etcpak 0.9.15 on
CPython 3.11: with the AVX-512 build meshbake loads (meshbake.io.bc) 34.4 s against a 20.9 s floor
(CPU 17.7 s against 10.3 s); etcpak's portable build in the same conditions 46.0 s against 32.6 s
(CPU 23.5 s against 15.4 s). At load 4.3-4.9: 16.8 s against 10.1 s (CPU 16.9 s against 10.0 s:
one core's worth was free). Before (portable, load 2.4-4.3): 35.9 s against 23.6 s. The target
(< 10 s at 4096^2) is not shown met: the work is ~17 CPU seconds, ~8.5 s on two free cores at best.

    nice -n 10 python benchmarks/bench_compress.py [--size 4096] [--toksvig] [--repeat 1] [--portable]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import time
from types import SimpleNamespace

import numpy as np

from meshbake.baking.compressed import normal_levels, packed_levels, rgba8, srgb_rgba, textures
from meshbake.baking.packing import packed_textures
from meshbake.baking.settings import BakeSettings
from meshbake.io import bc
from meshbake.mesh import mips


def make_result(size: int, toksvig: bool):
    y, x = (np.mgrid[0:size, 0:size].astype(np.float32) + 0.5) / size
    rng = np.random.default_rng(1)
    tau = np.float32(2 * np.pi)
    gx = 0.3 * np.cos(tau * 6 * x) * np.sin(tau * 4 * y) + 0.05 * np.sin(tau * 200 * x)
    gy = 0.3 * np.sin(tau * 6 * x) * np.cos(tau * 4 * y) + 0.05 * np.cos(tau * 170 * y)
    n = np.dstack([-gx, -gy, np.ones_like(gx)])
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    mr = np.dstack([np.zeros_like(x), 0.3 + 0.4 * (x > 0.5) + 0.05 * np.sin(tau * 30 * y), (y > 0.6).astype(np.float32)])
    grain = rng.normal(0, 0.01, (size, size, 1)).astype(np.float32)
    colour = np.dstack([0.4 + 0.3 * np.sin(tau * x), 0.5 + 0.2 * np.cos(tau * 3 * y), 0.3 + 0.2 * x, np.ones_like(x)])
    colour[..., :3] = np.clip(colour[..., :3] + grain, 0, 1)
    maps = {"normal": n.astype(np.float32), "ao": (0.6 + 0.4 * y).astype(np.float32), "metallic_roughness": mr,
            "base_color": colour.astype(np.float32)}
    settings = BakeSettings(maps="normal,ao,metallic-roughness,base-color", compress="bc", toksvig=toksvig)
    return SimpleNamespace(maps=maps, valid=np.ones((size, size), bool), settings=settings, report={})


def floor_inputs(result):
    """[(RGBA uint8 level, format)] of every level the files hold, built outside the timing."""
    out = [(rgba8(lv), "bc4") for lv in mips.mip_chain(result.maps["ao"])]  # the ORM's ao is also a map
    levels, lengths = normal_levels(result)
    out += [(rgba8(level), "bc5") for level in levels]
    orm = packed_textures(result)["orm"][1]  # the one packer, as --compress bc uses it
    toksvig = lengths if result.settings.toksvig else None
    out += [(rgba8(lv), "bc7") for lv in packed_levels(orm, result.valid, toksvig)]
    out += [(srgb_rgba(lv), "bc7_srgb") for lv in mips.mip_chain(result.maps["base_color"], result.valid)]
    return out


def cpu_s() -> float:
    """CPU seconds of this process and its reaped children (the encoder's pool): less load-dependent than wall."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def timed(fn, *args):
    """(result, wall s, CPU s) of ``fn(*args)``."""
    t0, c0 = time.perf_counter(), cpu_s()
    out = fn(*args)
    return out, time.perf_counter() - t0, cpu_s() - c0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=4096)
    ap.add_argument("--toksvig", action="store_true")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--portable", action="store_true", help="etcpak's portable build (as before the SIMD builds)")
    args = ap.parse_args(argv)
    if args.portable:
        os.environ["MESHBAKE_ETCPAK_BUILD"] = "portable"
    load = os.getloadavg()
    result = make_result(args.size, args.toksvig)
    inputs = floor_inputs(result)
    rows = []
    for _ in range(args.repeat):
        files, full, full_cpu = timed(textures, result, "baked")
        _, floor, floor_cpu = timed(bc.compress_many, inputs)
        rows.append((full, floor, full_cpu, floor_cpu))
    full, floor, full_cpu, floor_cpu = (float(np.median([r[i] for r in rows])) for i in range(4))
    out = {"size": args.size, "files": sorted(files), "bytes": sum(map(len, files.values())),
           "etcpak_build": bc.build(), "textures_s": round(full, 3), "encoder_floor_s": round(floor, 3),
           "ratio": round(full / floor, 3), "textures_cpu_s": round(full_cpu, 2),
           "encoder_floor_cpu_s": round(floor_cpu, 2), "target_s": 10.0, "meets_target": full < 10.0,
           "load_average_before_after": [round(load[0], 2), round(os.getloadavg()[0], 2)]}
    print(json.dumps(out) if args.json else "\n".join(f"{k}: {v}" for k, v in out.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
