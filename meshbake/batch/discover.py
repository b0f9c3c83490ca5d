"""Find the assets of a batch: NAME_high / NAME_low (/ NAME_cage) mesh files anywhere under a folder.

Contract
- ``discover(root, patterns=None, exclude=()) -> Discovery`` walks ``root``
  (sorted, so the order is stable; hidden folders and ``exclude`` folders,
  e.g. an output folder inside ``root``, are skipped). A file takes part when
  its extension is in ``meshbake.io.load.SUPPORTED`` and its stem matches a
  pattern ("*_high", "*_low", "*_cage" by default; case-insensitive, ``*`` is
  the asset name). Files of one name in one folder make one asset; the
  extensions may differ (rock_high.ply with rock_low.obj).
- ``Discovery.assets``: ``Found(name, folder, high, low, cage)`` for each name
  with exactly one high and one low (and at most one cage). ``name`` is spelled
  as in the low's file name; ``folder`` is relative to root in POSIX form
  ("" at the root); ``asset_id`` is "folder/name".
- ``Discovery.problems``: one dict per name that is not a complete asset, with
  ``id``, ``status`` ("unpaired" for a low without a high, a high without a
  low or a lone cage; "failed" for several files in one role or a file that
  is not a regular file, such as a FIFO or a device), ``reason``
  and ``files`` (relative paths). Nothing is ignored silently.
- ``lone_highs=True``: a name with only a high file is an asset with
  ``low=None`` (its low is to be decimated from the high, ``auto_low``);
  ``lone_high_problem(root, found, patterns)`` is its "unpaired" problem
  for a folder where ``auto_low`` is not set.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

from meshbake.core.paths import is_regular
from meshbake.io.load import SUPPORTED

from .config import DEFAULT_PATTERNS

ROLES = ("high", "low", "cage")


@dataclass(frozen=True)
class Found:
    name: str
    folder: str
    high: Path
    low: Path | None  # None: a lone high, see ``lone_highs``
    cage: Path | None = None

    @property
    def asset_id(self) -> str:
        return asset_id(self.folder, self.name)


@dataclass
class Discovery:
    assets: list
    problems: list


def asset_id(folder: str, name: str) -> str:
    return f"{folder}/{name}" if folder else name


def compile_pattern(pattern: str) -> re.Pattern:
    before, after = pattern.split("*")
    # DOTALL: a name with a newline in it is still an asset, never silently dropped.
    return re.compile(f"{re.escape(before)}(.+){re.escape(after)}", re.IGNORECASE | re.DOTALL)


def discover(root, patterns: dict | None = None, exclude=(), lone_highs: bool = False) -> Discovery:
    root = Path(root)
    patterns = {**DEFAULT_PATTERNS, **(patterns or {})}
    rx = {role: compile_pattern(p) for role, p in patterns.items()}
    skip = {Path(e).resolve() for e in exclude}
    assets, problems = [], []
    for dirpath, dirnames, filenames in os.walk(root):
        here = Path(dirpath)
        dirnames[:] = sorted(d for d in dirnames if not d.startswith(".") and (here / d).resolve() not in skip)
        folder = here.relative_to(root).as_posix()
        folder = "" if folder == "." else folder
        groups: dict[str, dict] = {}
        for fn in sorted(filenames):
            path = here / fn
            if path.suffix.lower() not in SUPPORTED or fn.startswith("."):
                continue
            for role in ROLES:  # first matching role wins when custom patterns overlap
                m = rx[role].fullmatch(path.stem)
                if m:
                    g = groups.setdefault(m.group(1).lower(), {r: [] for r in ROLES} | {"names": {}})
                    g[role].append(path)
                    g["names"][role] = m.group(1)
                    break
        for key in sorted(groups):
            odd = _irregular(root, groups[key])
            if odd:
                problems.append(odd)
                continue
            found, problem = _classify(root, folder, groups[key], patterns, lone_highs)
            (assets if found else problems).append(found or problem)
    return Discovery(assets, problems)


def _irregular(root: Path, g: dict):
    """A problem when a file of this asset is a FIFO, device, socket or broken link (reading could block)."""
    bad = [p for r in ROLES for p in g[r] if not is_regular(p)]
    if not bad:
        return None
    names = g["names"]
    name = names.get("low") or names.get("high") or names["cage"]
    files = [p.relative_to(root).as_posix() for r in ROLES for p in g[r]]
    return {"id": asset_id(_folder_of(root, bad[0]), name), "status": "failed", "files": files,
            "reason": f"{bad[0].relative_to(root).as_posix()}: not a regular file (a FIFO, device or broken "
                      "link); only regular files are read"}


def _folder_of(root: Path, path: Path) -> str:
    folder = path.parent.relative_to(root).as_posix()
    return "" if folder == "." else folder


def _classify(root: Path, folder: str, g: dict, patterns: dict, lone_highs: bool = False):
    names = g["names"]
    name = names.get("low") or names.get("high") or names["cage"]
    aid = asset_id(folder, name)
    rel = lambda paths: [p.relative_to(root).as_posix() for p in paths]  # noqa: E731
    files = rel(g["high"] + g["low"] + g["cage"])
    for role in ROLES:
        if len(g[role]) > 1:
            return None, {"id": aid, "status": "failed", "files": files,
                          "reason": f"several {role} files: {', '.join(rel(g[role]))} (keep one)"}
    high, low, cage = (g[r][0] if g[r] else None for r in ROLES)
    if high and low:
        return Found(name, folder, high, low, cage), None
    if high and not cage and lone_highs:
        return Found(name, folder, high, None), None
    want = {role: patterns[role].replace("*", name) for role in ROLES}
    if low:
        reason = f"low without a high: {rel([low])[0]} has no {want['high']} file next to it"
    elif high:
        return None, lone_high_problem(root, Found(name, folder, high, None, cage), patterns)
    else:
        reason = f"cage without a high and a low: {rel([cage])[0]}"
    return None, {"id": aid, "status": "unpaired", "files": files, "reason": reason}


def lone_high_problem(root: Path, found: Found, patterns: dict) -> dict:
    high = found.high.relative_to(root).as_posix()
    files = [high] + ([found.cage.relative_to(root).as_posix()] if found.cage else [])
    want = patterns["low"].replace("*", found.name)
    return {"id": found.asset_id, "status": "unpaired", "files": files,
            "reason": f"high without a low: {high} has no {want} file next to it (or set auto_low = N in "
                      "meshbake.toml to decimate the high)"}
