"""Incremental state of a batch: what was baked from which inputs and settings.

Contract
- The state lives in ``OUT/.meshbake-batch-state.json``: per asset id, the
  SHA-256 of each input file (high, low, cage; a .gltf also hashes the
  buffers and images it references), the settings that decide the outputs
  (``config.settings_key``), the meshbake version, the status of the last
  bake ("baked" or "failed") and the files it wrote (relative to OUT).
- ``decide(...)`` -> ("bake" | "skip", reason). An asset is skipped only when
  its last bake succeeded with the same input hashes, settings and meshbake
  version and all its output files still exist; otherwise the reason says
  what changed ("new", "low changed", "settings changed: size", ...).
- Hashes are by content: touching a file without changing it rebakes
  nothing. A file's size and mtime are kept next to its hash, and the hash is
  reused when both are unchanged and the file was already older than
  ``RACY_S`` seconds when it was hashed (so an edit within the same mtime
  tick can never be mistaken for "unchanged"); a .gltf is always rehashed.
- ``save()`` rewrites the file atomically (``meshbake.atomic.write_text``);
  a missing or unreadable state file means every asset is new.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path

from meshbake.atomic import write_text

STATE_NAME = ".meshbake-batch-state.json"
FORMAT = 1
RACY_S = 2.0
_CHUNK = 1 << 20


def file_digest(path: Path) -> str:
    h = hashlib.sha256()
    for p in [path] + _gltf_resources(path):
        h.update(p.name.encode() + b"\0")
        try:
            with open(p, "rb") as f:
                while chunk := f.read(_CHUNK):
                    h.update(chunk)
        except OSError:
            h.update(b"<missing>")  # the bake will report it; the hash just has to differ
    return h.hexdigest()


def _gltf_resources(path: Path) -> list:
    """External files a .gltf references (buffers, images), which are part of its content."""
    if path.suffix.lower() != ".gltf":
        return []
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        uris = [x.get("uri") for key in ("buffers", "images") for x in doc.get(key, [])]
    except (OSError, ValueError, AttributeError, TypeError):
        return []
    from urllib.parse import unquote

    return [path.parent / unquote(u) for u in uris if isinstance(u, str) and u and not u.startswith("data:")]


class State:
    def __init__(self, out):
        self.path = Path(out) / STATE_NAME
        self.assets: dict = {}
        try:
            data = json.loads(self.path.read_text(encoding="utf-8"))
            if data.get("format") == FORMAT and isinstance(data.get("assets"), dict):
                self.assets = data["assets"]
        except (OSError, ValueError, AttributeError):
            pass

    def inputs(self, aid: str, files: dict, root: Path) -> dict:
        """{role: {path, sha256, size, mtime_ns, hashed_ns}} for the files of one asset."""
        old = self.assets.get(aid, {}).get("inputs", {})
        out = {}
        for role, path in files.items():
            if path is None:
                continue
            st = path.stat()
            rel = path.relative_to(root).as_posix()
            prev = old.get(role) or {}
            same_stat = prev.get("size") == st.st_size and prev.get("mtime_ns") == st.st_mtime_ns
            if (prev.get("path") == rel and same_stat and prev.get("sha256") and path.suffix.lower() != ".gltf"
                    and st.st_mtime_ns < prev.get("hashed_ns", 0) - RACY_S * 1e9):  # .gltf: its buffers may change
                out[role] = prev
                continue
            hashed_ns = time.time_ns()
            out[role] = {"path": rel, "sha256": file_digest(path), "size": st.st_size,
                         "mtime_ns": st.st_mtime_ns, "hashed_ns": hashed_ns}
        return out

    def decide(self, aid: str, inputs: dict, key: dict, version: str, out: Path, force: bool) -> tuple:
        if force:
            return "bake", "forced (--force)"
        prev = self.assets.get(aid)
        if not prev:
            return "bake", "new"
        if prev.get("meshbake") != version:
            return "bake", f"meshbake version changed ({prev.get('meshbake')} -> {version})"
        changed = _changed_inputs(prev.get("inputs", {}), inputs)
        if changed:
            return "bake", changed
        old_key = prev.get("settings", {})
        diff = sorted(k for k in set(old_key) | set(key) if old_key.get(k) != key.get(k))
        if diff:
            return "bake", f"settings changed: {', '.join(diff)}"
        if prev.get("status") != "baked":
            return "bake", f"failed last time: {prev.get('reason') or 'unknown error'}"
        missing = [f for f in prev.get("outputs", []) if not (out / f).is_file()]
        if missing or not prev.get("outputs"):
            return "bake", f"outputs missing: {', '.join(Path(m).name for m in missing[:3])}" + \
                (" ..." if len(missing) > 3 else "")
        return "skip", "unchanged"

    def record(self, aid: str, status: str, inputs: dict, key: dict, version: str, outputs=(), reason=None):
        """Remember the outcome of a bake; returns the outputs of the previous bake no longer written."""
        prev = self.assets.get(aid, {})
        stale = sorted(set(prev.get("outputs", [])) - set(outputs)) if status == "baked" else []
        entry = {"status": status, "meshbake": version, "inputs": inputs, "settings": key,
                 "outputs": list(outputs) if status == "baked" else prev.get("outputs", []),
                 "time": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        if reason:
            entry["reason"] = reason
        self.assets[aid] = entry
        return stale

    def save(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        text = json.dumps({"format": FORMAT, "assets": self.assets}, indent=1, sort_keys=True)
        write_text(self.path, text + "\n")


def _changed_inputs(old: dict, new: dict) -> str | None:
    parts = []
    for role in ("high", "low", "cage"):
        a, b = old.get(role), new.get(role)
        if a is None and b is None:
            continue
        if a is None:
            parts.append(f"{role} added")
        elif b is None:
            parts.append(f"{role} removed")
        elif a.get("sha256") != b.get("sha256"):
            parts.append(f"{role} changed")
    return ", ".join(parts) or None


def remove_stale(out: Path, names) -> None:
    """Delete outputs an earlier bake of an asset wrote and this one did not (e.g. a map no longer asked for)."""
    for name in names:
        try:
            os.unlink(out / name)
        except OSError:
            pass
