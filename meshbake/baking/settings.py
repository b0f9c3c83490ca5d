"""Bake settings: the options of ``meshbake.bake``, checked and normalised by their declarations.

Contract
- ``BakeSettings(**options)``: every option of :data:`meshbake.baking.options.OPTIONS`
  as an attribute (``settings.size``), each checked by its declaration
  (``Option.check``: types, ranges, choices; ``size`` "N", "WxH", N or
  (W, H) -> (W, H); ``maps`` a comma string or list, either spelling ->
  registry names); an option not given takes its default. ``UsageError``
  naming the option for an unknown name or an invalid value.
  ``BakeSettings()`` holds the defaults.
- ``option(name)``: an option's value (a map option not given: its default,
  None = worked out at bake time). ``as_dict()``: the flat keyword form
  batch settings and reports use: every option that applies to every bake,
  and the map options given for a map asked for. ``unused_options()``:
  warnings for map options given without a map that uses them.
- ``make_settings(**options)``: ``BakeSettings(**options)``, plus the check
  that ``format="exr"`` and ``compress="bc"`` can be written (before any work).
"""

from __future__ import annotations

from meshbake.core.errors import UsageError

from .options import OPTIONS


class BakeSettings:
    def __init__(self, **options):
        for name in options:
            if name not in OPTIONS:
                raise UsageError(f"unknown option {name!r}")
        self._given = {n for n, v in options.items() if v is not None}
        for name, o in OPTIONS.items():
            setattr(self, name, o.check(options[name]) if name in options else o.check(o.default))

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
    if s.compress == "bc":
        from meshbake.io.bc import require as require_encoder

        require_encoder()
    return s
