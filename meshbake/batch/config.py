"""Batch settings: ``meshbake.toml`` files, merged key by key, then command-line overrides.

Contract
- A ``meshbake.toml`` holds bake options as top-level keys, named like the
  keyword arguments of ``meshbake.bake`` (``ray_distance``) or like the
  command-line flags (``ray-distance``): every option of
  :data:`meshbake.baking.options.OPTIONS` (size, samples, maps, ...,
  the maps' own such as ao_rays), each value of its declared TOML type
  (``Option.toml_error``) and checked by its declaration. ``maps`` is a list
  or a comma string, ``size`` an integer, "WxH" or [W, H]. ``auto_low = N`` (an integer >= 4)
  makes an asset that has only a high file bake onto its high decimated to N
  triangles (``meshbake.bake(high, None, decimate=N)``); it stays in the
  settings as ``auto_low`` and is not a bake option.
- The root file (``ASSETS/meshbake.toml``, or ``config=`` instead of it) may
  also have a ``[discover]`` table: ``high``, ``low`` and ``cage`` patterns,
  each a file stem with one ``*`` standing for the asset name (defaults
  "*_high", "*_low", "*_cage"; matched case-insensitively).
- ``settings_for(folder)``: defaults <- root file <- each subfolder's file on
  the way down to ``folder`` (the nearer one wins, key by key) <- overrides.
  Returns the normalised options (``make_settings(...).as_dict()``) and the
  files that took part.
- Errors: ``UsageError`` naming the file and key for an unknown key, a value
  of the wrong type or an invalid value, and for a TOML syntax error.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from meshbake.baking.options import OPTIONS
from meshbake.baking.settings import make_settings
from meshbake.core.errors import UsageError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on 3.10 only
    import tomli as tomllib

CONFIG_NAME = "meshbake.toml"
AUTO_LOW = "auto_low"  # not a bake option: how to make a missing low
DEFAULT_PATTERNS = {"high": "*_high", "low": "*_low", "cage": "*_cage"}


def option_names() -> tuple:
    """The bake options a meshbake.toml may set (auto_low aside): every declared option."""
    return tuple(OPTIONS)


def option_key(name: str) -> str:
    """The kwarg name of an option spelled either way ("ray-distance" -> "ray_distance")."""
    return name.replace("-", "_")


def check_options(options: dict, where: str) -> dict:
    """Validate ``{name: value}`` (either spelling); returns it keyed by kwarg name."""
    out = {}
    for name, value in options.items():
        key = option_key(name)
        if key == "cage":
            raise UsageError(f"{where}: '{name}' cannot be a batch setting: put NAME_cage.EXT next to "
                             "NAME_low.EXT")
        if key not in OPTIONS and key != AUTO_LOW:
            raise UsageError(f"{where}: unknown key '{name}' (allowed: {', '.join(option_names() + (AUTO_LOW,))})")
        if key == AUTO_LOW:
            if isinstance(value, bool) or not isinstance(value, int) or value < 4:
                raise UsageError(f"{where}: '{name}' must be a triangle count >= 4, got {value!r}")
            out[key] = value
            continue
        expected = OPTIONS[key].toml_error(value)
        if expected is not None:
            raise UsageError(f"{where}: '{name}' must be {expected}, got {value!r}")
        try:
            value = OPTIONS[key].check(value)
        except UsageError as exc:
            raise UsageError(f"{where}: '{name}': {exc}") from None
        if isinstance(value, tuple):
            value = list(value)
        out[key] = value
    return out


def read_toml(path: Path) -> dict:
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"{path}: invalid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise UsageError(f"{path}: invalid TOML: not UTF-8 text (byte {exc.start})") from None
    except OSError as exc:
        raise UsageError(f"{path}: cannot read: {exc.strerror or exc}") from None


def check_patterns(patterns: dict, where: str, base: dict = DEFAULT_PATTERNS, label="discover.{}") -> dict:
    out = dict(base)
    for role, pattern in patterns.items():
        if role not in DEFAULT_PATTERNS:
            raise UsageError(f"{where}: unknown key '{label.format(role)}' (allowed: high, low, cage)")
        if not isinstance(pattern, str) or pattern.count("*") != 1 or "/" in pattern or os.sep in pattern:
            raise UsageError(f"{where}: '{label.format(role)}' must be a file stem with one '*' for the asset "
                             f"name, e.g. \"*_{role}\", got {pattern!r}")
        out[role] = pattern
    if len({p.lower() for p in out.values()}) != len(out):
        raise UsageError(f"{where}: the high, low and cage patterns must differ")
    return out


class Config:
    """The settings of one ASSETS tree; files are read once and cached."""

    def __init__(self, root, config=None, overrides: dict | None = None, patterns: dict | None = None):
        self.root = Path(root)
        self._files: dict[Path, dict] = {}
        raw_patterns = {}
        if isinstance(config, dict):
            config = dict(config)
            raw_patterns = config.pop("discover", {})
            self.base = check_options(config, "config")
            self.base_file = None
        else:
            path = Path(config) if config is not None else self.root / CONFIG_NAME
            if config is not None and not path.is_file():
                raise UsageError(f"{path}: no such config file")
            data = read_toml(path) if path.is_file() else {}
            raw_patterns = data.pop("discover", {})
            if not isinstance(raw_patterns, dict):
                raise UsageError(f"{path}: 'discover' must be a table")
            self.base = check_options(data, str(path))
            self.base_file = path if path.is_file() else None
        self.patterns = check_patterns(raw_patterns, str(self.base_file or "config"))
        self.patterns = check_patterns(patterns or {}, "command line", self.patterns, label="--{}-pattern")
        self.overrides = check_options(overrides or {}, "command line")

    def _folder_file(self, folder: Path) -> dict:
        if folder not in self._files:
            path = folder / CONFIG_NAME
            data = read_toml(path) if path.is_file() else {}
            if "discover" in data:
                raise UsageError(f"{path}: '[discover]' patterns may only be set in the root {CONFIG_NAME}")
            self._files[folder] = check_options(data, str(path)) if path.is_file() else None
        return self._files[folder]

    def settings_for(self, folder: str) -> tuple[dict, list[str]]:
        """(normalised options, config files used) for an asset in ``root/folder``."""
        merged, used = dict(self.base), [str(self.base_file)] if self.base_file else []
        here = self.root  # the root file (or config=, which replaces it) is the base already
        for part in (p for p in folder.split("/") if p):
            here = here / part
            data = self._folder_file(here)
            if data is not None:
                merged.update(data)
                used.append(str(here / CONFIG_NAME))
        merged.update(self.overrides)
        auto_low = merged.pop(AUTO_LOW, None)
        try:
            settings = make_settings(**merged).as_dict()
        except UsageError as exc:  # each key was valid alone; a combination is not
            raise UsageError(f"settings for {folder or '.'} (from {', '.join(used) or 'defaults'}): {exc}") \
                from None
        if auto_low is not None:
            settings[AUTO_LOW] = auto_low
        return settings, used


def settings_key(settings: dict) -> dict:
    """The part of the settings that decides the outputs (compared for incremental bakes): every
    option but those declared ``in_key=False`` (how fast, not what: threads, unwrap_timeout)."""
    return {k: v for k, v in settings.items() if k not in OPTIONS or OPTIONS[k].in_key}
