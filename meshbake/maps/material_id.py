"""The material-ID map: ``{stem}_material_id.png``, 8-bit RGB.

Contract
- Each texel is the material of most of its samples' hit faces (never a
  blend: ``combine="majority"``, ties to the material listed first), painted
  in that material's colour; background black. A high without materials is
  one material, "default".
- A material's colour depends on its name only (the same name gets the same
  colour in every bake and every asset): hue = the first 32 bits of the
  name's SHA-256 over the colour wheel, saturation 0.8, value 0.95 or 0.75
  (the next bit). Two materials of one high whose colours come within 12
  degrees of hue at the same value are a warning (rename one).
- ``BakeResult.maps["material_id"]``: (H, W) float32 material index into the
  report's ``maps.material_id.colors`` ({name: "#rrggbb"}, every material of
  the high, in index order), -1 for the background. Stays PNG with
  ``--format exr``.
"""

from __future__ import annotations

import colorsys
import hashlib

from .spec import MapSpec

_CLOSE_HUE = 12 / 360


def name_colour(name: str) -> tuple:
    """(r, g, b) in [0, 1] of a material name (see the module contract)."""
    digest = hashlib.sha256(name.encode("utf-8")).digest()
    hue = int.from_bytes(digest[:4], "big") / 2 ** 32
    value = 0.95 if digest[4] & 1 else 0.75
    return colorsys.hsv_to_rgb(hue, 0.8, value), hue, value


def hex_colour(rgb) -> str:
    return "#" + "".join(f"{int(round(c * 255)):02x}" for c in rgb)


def prepare(high, settings, warn):
    from meshbake.io.surface import surface_of

    surface = surface_of(high)
    names = surface.names()
    seen = []
    for name in names:
        _, hue, value = name_colour(name)
        for other, h, v in seen:
            if v == value and min(abs(h - hue), 1 - abs(h - hue)) < _CLOSE_HUE:
                warn.append(f"material-id: materials {other!r} and {name!r} get nearly the same colour")
        seen.append((name, hue, value))
    return {"face_material": surface.face_material, "names": names}


def sample(s):
    import numpy as np

    return s.prepared["material_id"]["face_material"][s.face][None].astype(np.float32)


def report(values, valid, state):
    return {"colors": {n: hex_colour(name_colour(n)[0]) for n in state["names"]}}


def image(result, m, convention=None):
    import numpy as np

    names = list(result.report["maps"]["material_id"]["colors"])
    palette = np.array([(0.0, 0.0, 0.0)] + [name_colour(n)[0] for n in names])  # row 0: background
    return palette[np.asarray(m, dtype=np.int64) + 1], 8, None


MAP = MapSpec(name="material_id",
              suffix="_material_id.png", channels=1, combine="majority", background=-1.0, sample=sample,
              image=image, report=report, prepare=prepare)
