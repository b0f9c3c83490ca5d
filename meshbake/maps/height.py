"""The height map: ``{stem}_height.png``.

Signed distance from the low to the hit along the ray normal (with a cage: along the ray), object units,
mean over a texel's samples (float64 sums); background 0; 16-bit grayscale
normalised over the baked texels, the range in ``meshbake:height_min`` /
``meshbake:height_max`` and in the report (``maps.height.min/max``).
"""

from __future__ import annotations

from .spec import MapSpec, range_image, range_report, raw


def sample(s):
    return s.height[None]


def image(result, m, convention=None):
    info = result.report["maps"]["height"]
    img, text = range_image(m, info["min"], info["max"], "height")
    return img, 16, text


MAP = MapSpec(name="height", suffix="_height.png",
              channels=1, combine="mean", background=0.0, sample=sample, image=image,
              needs=frozenset({"height"}), report=range_report, accumulate="float64", exr=raw)
