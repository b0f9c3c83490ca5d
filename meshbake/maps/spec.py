"""How a map is made, declared in one record: the :class:`MapSpec`.

Contract
- ``MapSpec`` fields: ``name`` (the library name and ``BakeResult.maps`` key;
  the ``--maps`` spelling is ``name`` with "-" for "_"), ``help`` (one line for
  ``--help``: the map's line in :mod:`meshbake.maps.catalogue` unless given;
  its ``options`` are declared there too), ``suffix`` (the file name after
  the stem), ``needs`` (what
  the map reads from a sample, see :mod:`meshbake.maps.samples`; "shading": the
  high's normal texture, :mod:`meshbake.maps.shading`),
  ``channels`` (1, 3 or 4), ``combine`` (how a texel's samples become its value:
  "mean", "normalised" mean of vectors, "majority" (the most frequent of
  integer labels, never a blend; ties to the smaller label) or "mask" for maps
  made from the hit counts alone), ``background`` (value outside the charts), ``sample``
  (Samples -> (channels, hits) values, or None for "mask"), ``image``
  ((result, array, convention) -> (image in [0, 1], bit depth, PNG text
  chunks)), ``report`` ((array, valid) -> the report entry, or None),
  ``gltf_slot`` (the glTF material texture it fills, or None), ``rays``
  (settings -> rays of its own per texel, for sizing the work; None when it casts none), ``accumulate`` (the dtype
  of its sums), ``prepare`` ((high mesh, settings, warnings list) -> state,
  once per bake before the bands are cast; the state is ``Samples.prepared[name]`` and
  the third argument of ``report``), ``srgb`` (the PNG is sRGB colour, not
  linear data), ``exr`` ((result, array, convention) -> float32 raw values
  for ``--format exr``, or None: the map stays PNG) and ``slots`` (the
  material texture slots it reads, :meth:`meshbake.io.surface.Material.ref`:
  their textures are read ahead, on threads, while the bake loads the rest), ``fixed``
  (channels whose every sample is the background's value: not summed, the map holds that value
  there; the metallic-roughness map's R).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

if TYPE_CHECKING:  # annotations only: imported where used, not at start-up
    import numpy as np

from .catalogue import HELP, map_options

NEEDS = ("high_normal", "frame", "height", "position", "rays", "shading")
COMBINES = ("mean", "normalised", "majority", "mask")


@dataclass(frozen=True)
class MapSpec:
    name: str
    suffix: str
    channels: int
    combine: str
    background: object
    image: Callable
    sample: Callable | None = None
    needs: frozenset = frozenset()
    report: Callable | None = None
    gltf_slot: str | None = None
    rays: Callable | None = None
    accumulate: str = "float32"  # a numpy dtype name
    prepare: Callable | None = None
    srgb: bool = False
    exr: Callable | None = None
    help: str = ""  # the catalogue's line when empty (a map made outside this package gives its own)
    slots: tuple = ()
    fixed: tuple = ()  # channels that hold their background value at every sample too: never summed

    def __post_init__(self):
        if not self.help:
            assert self.name in HELP, f"{self.name}: add its line to meshbake.maps.catalogue.HELP"
            object.__setattr__(self, "help", HELP[self.name])
        assert self.combine in COMBINES and set(self.needs) <= set(NEEDS), self.name
        assert (self.sample is None) == (self.combine == "mask"), self.name

    @property
    def options(self) -> tuple:
        """The map's own options (:data:`meshbake.maps.catalogue.OPTIONS` naming this map)."""
        return map_options(self.name)

    @property
    def cli_name(self) -> str:
        return self.name.replace("_", "-")

    @property
    def bytes_per_texel(self) -> int:
        """Sums, finished map and encoding per texel, for the memory estimate (measured for the normals)."""
        import numpy as np

        return 0 if self.combine == "mask" else self.channels * (2 * np.dtype(self.accumulate).itemsize + 2)


def range_image(values: np.ndarray, lo: float, hi: float, key: str) -> tuple:
    """Values -> ([0, 1] image over [lo, hi], the meshbake:{key}_min/max text chunks)."""
    import numpy as np

    img = (values - lo) / (hi - lo) if hi > lo else np.zeros_like(values)
    return np.clip(img, 0.0, 1.0), {f"meshbake:{key}_min": repr(float(lo)), f"meshbake:{key}_max": repr(float(hi))}


def raw(result, m, convention=None) -> np.ndarray:
    """The map's own values as float32 (``MapSpec.exr`` of maps stored in their units)."""
    import numpy as np

    return np.asarray(m, dtype=np.float32)


def range_report(values: np.ndarray, valid: np.ndarray) -> dict:
    """min and max over the texels that hold data (the range a normalised PNG stores)."""
    return {"min": float(values[valid].min()), "max": float(values[valid].max())}
