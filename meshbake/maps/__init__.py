"""maps: one module per baked map; imports core, mesh and io, never baking or above.

Contract
- ``MAPS``: {name: :class:`~meshbake.maps.spec.MapSpec`} in the order maps are
  listed in ``--help`` (:mod:`meshbake.maps.registry`; loaded on first use,
  since the map modules need numpy).
- ``OPTIONS``: {name: :class:`~meshbake.core.options.Option`} of every map
  option and ``option_maps(name)`` the maps that use it
  (:mod:`meshbake.maps.catalogue`, light: the CLI's ``--help`` reads it).
- Import-light: the map modules import numpy, mesh and io inside their functions too.

May import: meshbake.core, meshbake.mesh, meshbake.io (never meshbake.baking: the
pipeline imports the maps, not the other way round).
"""

from __future__ import annotations

from .catalogue import HELP, OPTIONS, option_maps

__all__ = ["HELP", "MAPS", "OPTIONS", "option_maps"]


def __getattr__(name):
    if name == "MAPS":
        from .registry import MAPS

        globals()["MAPS"] = MAPS
        return MAPS
    raise AttributeError(f"module 'meshbake.maps' has no attribute {name!r}")
