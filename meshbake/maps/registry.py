"""``MAPS``: {name: :class:`~meshbake.maps.spec.MapSpec`}, every map module's ``MAP``.

Contract
- In the order of :data:`meshbake.maps.catalogue.HELP` (the ``--help`` order).
  Adding a map = one module declaring ``MAP``, its line in the catalogue and
  one line here; the pipeline, finish, output, report, batch settings and the
  CLI loop over it.
"""

from __future__ import annotations

from . import (
    ao,
    base_color,
    bent_normal,
    curvature,
    emissive,
    height,
    material_id,
    metallic_roughness,
    misses,
    normal,
    object_normal,
    occlusion_texture,
    position,
    thickness,
)
from .catalogue import HELP

_MODULES = (normal, object_normal, height, misses, ao, bent_normal, thickness, position, curvature, base_color,
            material_id, metallic_roughness, emissive, occlusion_texture)
MAPS = {m.MAP.name: m.MAP for m in _MODULES}
assert tuple(MAPS) == tuple(HELP), "meshbake.maps.catalogue.HELP and the map modules differ"
