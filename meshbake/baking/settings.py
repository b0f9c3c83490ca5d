"""Bake settings: the options of ``meshbake.bake``, checked and normalised by their declarations.

Contract
- ``BakeSettings(**options)``: every option of :data:`meshbake.baking.options.OPTIONS`
  as an attribute (``settings.size``), each checked by its declaration
  (``Option.check``: types, ranges, choices; ``size`` "N", "WxH", N or
  (W, H) -> (W, H); ``maps`` a comma string or list, either spelling ->
  registry names); an option not given (or None) takes its default, or the
  ``preset``'s value (:mod:`meshbake.baking.presets`): an option given
  explicitly wins over the preset; ``given`` names those given,
  ``preset_report()`` is the report's ``preset``. ``UsageError``
  naming the option for an unknown name or an invalid value.
  ``BakeSettings()`` holds the defaults.
- ``option(name)``: an option's value (a map option not given: its default,
  None = worked out at bake time). ``as_dict()``: the flat keyword form
  batch settings and reports use: every option that applies to every bake,
  and the map options given for a map asked for. ``unused_options()``:
  warnings for map options given without a map that uses them.
- ``ao_rays`` not given, with ao or bent_normal asked for, is resolved here:
  :func:`meshbake.baking.denoise.default_ao_rays` (fewer with the denoiser installed).
- ``make_settings(**options)``: ``BakeSettings(**options)``, plus the checks
  that ``format="exr"`` and ``compress="bc"`` can be written and ``denoise="on"`` can denoise
  (before any work).
"""

from __future__ import annotations

from meshbake.core.errors import UsageError

from .options import OPTIONS
from .presets import PRESET_OPTIONS, apply_preset, preset_report


def _default_ao_rays() -> int:
    from .denoise import default_ao_rays

    return default_ao_rays()


_RESOLVED = {"ao_rays": _default_ao_rays}  # map options whose None default depends on what is installed


class BakeSettings:
    def __init__(self, **options):
        for name in options:
            if name not in OPTIONS:
                raise UsageError(f"unknown option {name!r}")
        self._given = frozenset(n for n, v in options.items() if v is not None)
        for name, o in OPTIONS.items():
            setattr(self, name, o.check(options[name]) if name in self._given else o.check(o.default))
        for name, value in apply_preset(self.preset, self._given).items():
            setattr(self, name, OPTIONS[name].check(value))
        for name, resolve in _RESOLVED.items():  # defaults worked out now, for the maps asked for
            if getattr(self, name) is None and set(OPTIONS[name].maps) & set(self.maps):
                setattr(self, name, resolve())

    @property
    def given(self) -> frozenset:
        """The options given (not None), before the preset filled the others."""
        return self._given

    def preset_report(self) -> dict | None:
        """The report's ``preset`` (None without one): meshbake.baking.presets.preset_report."""
        return preset_report(self.preset, {n: getattr(self, n) for n in PRESET_OPTIONS})

    def option(self, name: str):
        """An option's value: as given, else its default (None = worked out at bake time)."""
        return getattr(self, name)

    @property
    def map_options(self) -> dict:
        """{name: value} of the map options given."""
        return {n: getattr(self, n) for n in OPTIONS if n in self._given and OPTIONS[n].maps is not None}

    def as_dict(self) -> dict:
        """Flat options (the keyword arguments of ``bake``), map options only for the maps asked for."""
        out = {}
        for name, o in OPTIONS.items():
            if o.maps is None or (name in self._given and set(o.maps) & set(self.maps)):
                value = getattr(self, name)
                out[name] = list(value) if isinstance(value, tuple) else value
        return out

    def unused_options(self) -> list:
        """Warnings for map options given without any map that uses them."""
        out = []
        for name in self.map_options:
            users = OPTIONS[name].maps
            if not set(users) & set(self.maps):
                out.append(f"{OPTIONS[name].flag} has no effect without --maps "
                           + " or ".join(m.replace("_", "-") for m in users))
        return out

    def __repr__(self) -> str:
        return f"BakeSettings({', '.join(f'{k}={v!r}' for k, v in self.as_dict().items())})"


def make_settings(**options) -> BakeSettings:
    s = BakeSettings(**options)
    if s.format == "exr":
        from meshbake.io.exr import require

        require()  # before any work: a one-line error telling how to install it
    if s.denoise == "on" and set(s.maps) & set(OPTIONS["denoise"].maps):
        from .denoise import require as require_denoiser

        require_denoiser()
    if s.compress == "bc":
        from meshbake.io.bc import require as require_encoder

        require_encoder()
    return s
