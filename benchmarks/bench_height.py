"""height_to_normal on a 4096^2 map against one numpy pass over the same array (a bandwidth floor).

    python benchmarks/bench_height.py [--size 4096]

Prints the library call's wall time (best of 5), the floor, their ratio, and the PNG encode
time of the result separately (8- and 16-bit).
"""

import argparse
import json

import numpy as np
from timing import best

import meshbake
from meshbake.io.png import encode_png
from meshbake.mesh.encode import vectors_to_rgb


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=4096)
    n = ap.parse_args().size
    y, x = np.mgrid[0:n, 0:n].astype(np.float32) / n
    height = (0.5 + 0.4 * np.sin(9 * x) * np.cos(7 * y)).astype(np.float32)
    floor = best(lambda: height * np.float32(2.0))
    call = best(lambda: meshbake.height_to_normal(height, strength=3.0))
    normals = meshbake.height_to_normal(height, strength=3.0)
    rgb = vectors_to_rgb(normals)
    enc8 = best(lambda: encode_png(rgb, bit_depth=8), repeat=2)
    enc16 = best(lambda: encode_png(rgb, bit_depth=16), repeat=2)
    print(json.dumps({"size": n, "height_to_normal_s": round(call, 3), "numpy_pass_s": round(floor, 4),
                      "ratio_vs_numpy_pass": round(call / floor, 1), "png_encode_8bit_s": round(enc8, 3),
                      "png_encode_16bit_s": round(enc16, 3)}))


if __name__ == "__main__":
    main()
