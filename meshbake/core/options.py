"""One declaration per option: the :class:`Option` record, and everything derived from it.

Contract
- ``Option`` declares one keyword of ``meshbake.bake``, which is also a
  ``meshbake.toml`` key and (with "-" for "_") a ``bake``/``batch`` flag:
  ``name``, ``kind`` (int, float, str or bool), ``default`` (None = worked
  out at bake time; ``default_help`` then says how), ``help`` (one line,
  without the default: :meth:`describe` appends it), ``choices``,
  ``lo``/``hi`` (inclusive bounds; a float option without ``hi`` is capped at
  :data:`meshbake.core.validate.LIMIT`), ``positive`` (a number > 0),
  ``maps`` (the maps that use it; None = every bake), ``metavar``,
  ``in_key`` (False for what changes only how fast a bake runs: left out of
  the batch incremental key), ``parse`` (a normaliser used instead of the
  kind's check, e.g. size "WxH" -> (W, H)), ``accepts``/``accepts_help``
  (the TOML value types when not the kind's), ``cli_type`` (argparse's
  ``type`` when not the kind), ``exclusive`` (a name shared by flags that
  exclude each other).
- ``check(value)`` -> the validated, normalised value (None stays None when
  the default is None; for a map's option None means "not given"); ``UsageError`` naming the option (``label``, the flag
  spelling) otherwise. ``toml_error(value)`` -> None, or what the TOML value
  should have been ("an integer"): the type check before ``check``.
- ``describe()`` -> the help text stating the range and default (``--help``,
  ``bake``'s docstring, docs);
  ``argparse_kwargs()`` -> the keyword arguments of ``add_argument``.
- ``collect(*options)`` -> {name: Option}, refusing a name declared twice.
- Imports nothing heavy: the CLI builds its parsers from these records
  before numpy is loaded.
"""

from __future__ import annotations

KINDS = (int, float, str, bool)
_TOML = {int: ((int,), "an integer"), float: ((int, float), "a number"), str: ((str,), "a string"),
         bool: ((bool,), "true or false")}
_FIELDS = dict(choices=None, lo=None, hi=None, positive=False, maps=None, metavar=None, default_help=None,
               in_key=True, parse=None, accepts=None, accepts_help=None, cli_type=None, exclusive=None)


class Option:
    """One option, frozen (a plain class: dataclasses would cost ``--help`` its import time)."""

    __slots__ = ("name", "kind", "default", "help", *_FIELDS)

    def __init__(self, name: str, kind: type, default, help: str, **fields):
        unknown = set(fields) - set(_FIELDS)
        if unknown:
            raise TypeError(f"Option {name!r}: unknown fields {', '.join(sorted(unknown))}")
        for key, value in {"name": name, "kind": kind, "default": default, "help": help, **_FIELDS,
                           **fields}.items():
            object.__setattr__(self, key, value)
        assert kind in KINDS, f"{name}: kind must be one of {KINDS}"
        assert default is not None or self.default_help, f"{name}: say what a None default means"
        assert "default" not in help, f"{name}: describe() states the default"

    def __setattr__(self, key, value):
        raise AttributeError(f"Option {self.name!r} is frozen")

    def __repr__(self) -> str:
        return f"Option({self.name!r}, {self.kind.__name__}, {self.default!r})"

    @property
    def flag(self) -> str:
        return "--" + self.label

    @property
    def label(self) -> str:
        """The name in messages: the flag's spelling ("bit-depth")."""
        return self.name.replace("_", "-")

    def check(self, value):
        from meshbake.core import validate
        from meshbake.core.errors import UsageError

        if value is None and (self.default is None or self.maps is not None):
            return self.default
        if self.parse is not None:
            return self.parse(value)
        if self.kind is bool:
            if not isinstance(value, bool):
                raise UsageError(f"{self.label} must be True or False, got {value!r}")
            return value
        if self.kind is str:
            if self.choices is None:
                if not isinstance(value, str):
                    raise UsageError(f"{self.label} must be a string, got {value!r}")
                return value
            return validate.choice(self.label, value, self.choices)
        if self.kind is int:
            value = validate.integer(self.label, value, self.lo, self.hi)
        else:
            hi = validate.LIMIT if self.hi is None else self.hi
            value = validate.number(self.label, value, self.lo, hi, positive=self.positive)
        if self.choices is not None and value not in self.choices:
            raise UsageError(f"{self.label} must be one of {', '.join(map(str, self.choices))}, got {value}")
        return value

    def toml_error(self, value) -> str | None:
        types, expected = (self.accepts, self.accepts_help) if self.accepts else _TOML[self.kind]
        # bool is an int in Python: `samples = true` is refused, a bool option takes only bools.
        if not isinstance(value, types) or (isinstance(value, bool) and bool not in types):
            return expected
        return None

    def default_text(self) -> str:
        if self.default_help is not None:
            return self.default_help
        if self.kind is bool:
            return "on" if self.default else "off"
        if self.kind is float:
            return f"{self.default:g}"
        return str(self.default)

    def describe(self) -> str:
        """The one-line help with its range (an int option bounded on both sides) and its default."""
        span = f", {self.lo:g} to {self.hi:g}" if self.kind is int and None not in (self.lo, self.hi) else ""
        sep = ": " if self.default_help and " " in self.default_help else " "
        return f"{self.help}{span} (default{sep}{self.default_text()})"

    def argparse_kwargs(self) -> dict:
        kw = dict(dest=self.name, help=self.describe().replace("%", "%%"))
        if self.kind is bool:
            return dict(kw, action="store_true", default=self.default)
        # A map's option absent from the command line stays unset (None): given without its map, it warns.
        kw.update(type=self.cli_type or self.kind, default=None if self.maps is not None else self.default)
        if self.choices is not None and self.metavar is None:
            kw["choices"] = self.choices
        if self.metavar is not None:
            kw["metavar"] = self.metavar
        return kw


def collect(*options: Option) -> dict:
    out = {}
    for o in options:
        assert o.name not in out or out[o.name] is o, f"option {o.name!r} declared twice"
        out[o.name] = o
    return out
