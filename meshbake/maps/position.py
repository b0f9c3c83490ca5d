"""The position map: ``{stem}_position.png``.

Contract
- Per sample, the hit point on the high in object space (x, y, z), the mean
  over a texel's samples (float64 sums); background 0. ``BakeResult.maps``
  holds it in object units, (H, W, 3).
- Written as 16-bit RGB, each axis normalised over the bounding box of the
  baked texels; the box in the text chunks ``meshbake:position_min`` and
  ``meshbake:position_max`` ("x,y,z") and in the report
  (``maps.position.min/max``, lists), so value = min + rgb * (max - min).
  An axis the bake does not span (a flat plane's z) is written 0.
"""

from __future__ import annotations

from .spec import MapSpec, raw


def sample(s):
    return s.position


def report(values, valid):
    v = values[valid]
    return {"min": v.min(axis=0).tolist(), "max": v.max(axis=0).tolist()}


def image(result, m, convention=None):
    import numpy as np

    info = result.report["maps"]["position"]
    lo, hi = np.asarray(info["min"]), np.asarray(info["max"])
    span = hi - lo
    img = np.where(span > 0, (m - lo) / np.where(span > 0, span, 1.0), 0.0)
    text = {"meshbake:position_min": ",".join(repr(float(x)) for x in lo),
            "meshbake:position_max": ",".join(repr(float(x)) for x in hi)}
    return np.clip(img, 0.0, 1.0), 16, text


MAP = MapSpec(name="position",
              suffix="_position.png", channels=3, combine="mean", background=0.0, sample=sample, image=image,
              needs=frozenset({"position"}), report=report, accumulate="float64", exr=raw)
