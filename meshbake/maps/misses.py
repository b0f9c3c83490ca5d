"""The misses map: ``{stem}_misses.png``, a debug mask.

1 on chart texels whose rays all missed the high, 0 elsewhere (not padded);
8-bit grayscale, white = no hit.
"""

from __future__ import annotations

from .spec import MapSpec


def image(result, m, convention=None):
    return m, 8, None


MAP = MapSpec(name="misses", suffix="_misses.png",
              channels=1, combine="mask", background=0.0, image=image)
