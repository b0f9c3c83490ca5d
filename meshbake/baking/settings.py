"""Bake settings: the options of ``meshbake.bake``, checked and normalised in one place.

Contract
- ``BakeSettings``: every option of a bake (map options in ``map_options``);
  ``as_dict()`` is the flat keyword form batch settings and reports use.
- ``make_settings(**options) -> BakeSettings``: validates every value with
  ``meshbake.core.validate`` (types, ranges, choices) and normalises ``size``
  ("N", "WxH", N or (W, H) -> (W, H)) and ``maps`` (a comma string or list,
  either spelling -> registry names); ``UsageError`` naming the option otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from meshbake.core import validate
from meshbake.core.errors import UsageError
from meshbake.core.validate import parse_size
from meshbake.maps import MAPS, OPTIONS, option_maps
from meshbake.mesh.encode import check_convention
from meshbake.mesh.normals import RAY_NORMAL_MODES
from meshbake.mesh.raster import VALID_SAMPLES
from meshbake.mesh.tangent_space import METHODS as TANGENT_METHODS
from meshbake.mesh.udim import UDIM_MODES
from meshbake.mesh.uv_unwrap import UNWRAP_MODES

from .groups import MATCH_MODES, OCCLUDER_MODES

MAP_NAMES = tuple(MAPS)  # kept for callers; the registry itself is meshbake.maps.MAPS


@dataclass
class BakeSettings:
    size: tuple = (1024, 1024)
    samples: int = 4
    maps: tuple = ("normal", "object_normal")
    ray_distance: float | None = None
    padding: int = 16
    normal_convention: str = "opengl"
    bit_depth: int = 8
    unwrap: str = "auto"
    threads: int | None = None
    ray_normals: str = "averaged"
    keep_backfaces: bool = False
    unwrap_timeout: float = 300.0
    match: str = "auto"  # bake groups: auto, by-name, off, fallback-all (meshbake.baking.groups)
    ao_occluders: str = "all"  # what ao/thickness rays meet: the whole high or the sample's group
    udim: str = "auto"  # UDIM tiles: auto (when UVs are laid out as tiles), on or off (meshbake.mesh.udim)
    tangents: str = "mikktspace"
    format: str = "png"  # "exr": float maps as 32-bit OpenEXR (meshbake.io.exr)
    map_options: dict = field(default_factory=dict)  # {option: value} given for the maps' own options

    def option(self, name: str):
        """A map option's value: as given, else its default (None = worked out at bake time)."""
        return self.map_options.get(name, OPTIONS[name].default)

    def as_dict(self) -> dict:
        """Flat options (the keyword arguments of ``bake``), map options only for the maps asked for."""
        d = dict(self.__dict__)
        d["size"] = list(self.size)
        d["maps"] = list(self.maps)
        del d["map_options"]
        d.update({k: v for k, v in self.map_options.items() if set(option_maps(k)) & set(self.maps)})
        return d

    def unused_options(self) -> list:
        """Warnings for map options given without any map that uses them."""
        out = []
        for name in self.map_options:
            users = option_maps(name)
            if not set(users) & set(self.maps):
                out.append(f"{OPTIONS[name].flag} has no effect without --maps "
                           + " or ".join(m.replace("_", "-") for m in users))
        return out


MAX_PADDING = 1024
MAX_THREADS = 256
MAX_UNWRAP_TIMEOUT = 86400.0
FORMATS = ("png", "exr")



def normalise_maps(maps) -> tuple:
    if isinstance(maps, str):
        maps = [m for m in maps.split(",") if m.strip()]
    if not isinstance(maps, (list, tuple)) or not all(isinstance(m, str) for m in maps):
        raise UsageError(f"maps must be a comma list or a list of map names, got {maps!r}")
    out = []
    for m in maps:
        key = m.strip().replace("-", "_")
        if key not in MAPS:
            raise UsageError(f"unknown map {m!r} (choose from {', '.join(s.cli_name for s in MAPS.values())})")
        if key not in out:
            out.append(key)
    if not out:
        raise UsageError("no maps asked for")
    return tuple(out)


def check_map_options(options: dict) -> dict:
    """{name: validated value} of map options; UsageError for unknown names and invalid values."""
    out = {}
    for name, value in options.items():
        if name not in OPTIONS:
            raise UsageError(f"unknown option {name!r}")
        value = OPTIONS[name].validate(value)
        if value is not None:
            out[name] = value
    return out


def make_settings(**kw) -> BakeSettings:
    extra = {k: kw.pop(k) for k in list(kw) if k in OPTIONS}
    s = BakeSettings(**kw)
    s.map_options = {**check_map_options(s.map_options), **check_map_options(extra)}
    s.size = parse_size(s.size)
    s.maps = normalise_maps(s.maps)
    s.samples = validate.integer("samples", s.samples)
    if s.samples not in VALID_SAMPLES:
        raise UsageError(f"samples must be one of {', '.join(map(str, VALID_SAMPLES))}, got {s.samples}")
    s.bit_depth = validate.integer("bit depth", s.bit_depth)
    if s.bit_depth not in (8, 16):
        raise UsageError(f"bit depth must be 8 or 16, got {s.bit_depth}")
    s.padding = validate.integer("padding", s.padding, 0, MAX_PADDING)
    validate.choice("unwrap", s.unwrap, UNWRAP_MODES)
    validate.choice("ray normals", s.ray_normals, RAY_NORMAL_MODES)
    validate.choice("match", s.match, MATCH_MODES)
    validate.choice("ao occluders", s.ao_occluders, OCCLUDER_MODES)
    validate.choice("udim", s.udim, UDIM_MODES)
    validate.choice("tangents", s.tangents, TANGENT_METHODS)
    if s.ray_distance is not None:
        s.ray_distance = validate.number("ray distance", s.ray_distance, hi=validate.LIMIT, positive=True)
    if s.threads is not None:
        s.threads = validate.integer("threads", s.threads, 1, MAX_THREADS)
    if not isinstance(s.keep_backfaces, bool):
        raise UsageError(f"keep_backfaces must be True or False, got {s.keep_backfaces!r}")
    s.unwrap_timeout = validate.number("unwrap timeout", s.unwrap_timeout, hi=MAX_UNWRAP_TIMEOUT, positive=True)
    validate.choice("format", s.format, FORMATS)
    if s.format == "exr":
        from meshbake.io.exr import require

        require()  # before any work: a one-line error telling how to install it
    try:
        check_convention(s.normal_convention)
    except (ValueError, TypeError) as exc:
        raise UsageError(str(exc)) from None
    return s
