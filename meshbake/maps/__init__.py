"""The maps a bake can make: one module per map, named in one registry.

Contract
- ``MAPS``: {name: :class:`~meshbake.maps.spec.MapSpec`} in the order maps are
  listed in ``--help``. Adding a map = one module declaring ``MAP`` plus one
  line here; the pipeline, finish, output, report, batch settings and the CLI
  loop over it.
- ``OPTIONS``: {name: Option} of every map option; ``option_maps(name)`` the
  maps that use it.
- Import-light: the map modules import numpy, mesh and io inside their
  functions, so reading the registry (``meshbake --help``, the batch planner)
  costs no numpy (``samples``, ``vote`` and ``hemisphere``'s functions are
  the bake's, loaded when it runs).

May import: meshbake.core, meshbake.mesh, meshbake.io (never meshbake.baking: the
pipeline imports the maps, not the other way round).
"""

from __future__ import annotations

from . import (
    ao,
    base_color,
    bent_normal,
    curvature,
    height,
    material_id,
    misses,
    normal,
    object_normal,
    position,
    thickness,
)

MAPS = {
    "normal": normal.MAP,
    "object_normal": object_normal.MAP,
    "height": height.MAP,
    "misses": misses.MAP,
    "ao": ao.MAP,
    "bent_normal": bent_normal.MAP,
    "thickness": thickness.MAP,
    "position": position.MAP,
    "curvature": curvature.MAP,
    "base_color": base_color.MAP,
    "material_id": material_id.MAP,
}

OPTIONS = {o.name: o for spec in MAPS.values() for o in spec.options}  # shared options appear once


def option_maps(name: str) -> tuple:
    """Names of the maps that use option ``name``."""
    return tuple(m for m, spec in MAPS.items() if any(o.name == name for o in spec.options))
