"""Incremental state of a batch: what was baked from which inputs and settings.

Contract
- The state lives in ``OUT/.meshbake-batch-state.json``: per asset id, the
  SHA-256 of each input file (high, low, cage; a .gltf also hashes the
  buffers and images it references, an .obj its MTL files and their
  textures: ``meshbake.io.mtl.obj_resources``), the settings that decide the outputs
  (``config.settings_key``), the meshbake version, the status of the last
  bake ("baked" or "failed") and the files it wrote (relative to OUT).
- ``decide(...)`` -> ("bake" | "skip", reason). An asset is skipped only when
  its last bake succeeded with the same input hashes, settings and meshbake
  version and all its output files still exist; otherwise the reason says
  what changed ("new", "low changed", "settings changed: size", ...).
- Hashes are by content, every run: touching a file without changing it
  rebakes nothing, and a change that keeps size and mtime still rebakes. A
  .gltf's hash covers exactly the buffer files the loader reads
  (``meshbake.io.gltf_read.resources``); only regular files are opened.
- The state file is input from disk and not trusted: a file of the wrong
  shape is ignored with a note in ``State.problem`` (every asset rebakes);
  an asset entry of the wrong shape is dropped; output paths that are not
  relative paths inside OUT are dropped, so they are never checked,
  deleted or rewritten.
- ``save()`` rewrites the file atomically (``meshbake.core.atomic.write_text``);
  a missing state file means every asset is new.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path

from meshbake.core.atomic import write_text
from meshbake.core.paths import inside, is_regular

STATE_NAME = ".meshbake-batch-state.json"
FORMAT = 1
_CHUNK = 1 << 20


def file_digest(path: Path) -> str:
    """SHA-256 of a mesh file and of the files its loader reads (buffers, MTLs, textures; regular only)."""
    from meshbake.io.gltf_read import resources
    from meshbake.io.mtl import MtllibScanner, obj_resources

    h = hashlib.sha256()
    ext = path.suffix.lower()
    scanner = MtllibScanner() if ext == ".obj" else None
    _hash_file(h, path, scanner)  # an OBJ's mtllib lines are found in the same read
    extra = resources(path) if ext == ".gltf" else obj_resources(path, scanner.names()) if scanner else []
    for p in extra:
        _hash_file(h, p)
    return h.hexdigest()


def _hash_file(h, p: Path, scanner=None) -> None:
    h.update(p.name.encode() + b"\0")
    if not is_regular(p):  # a FIFO or device would block; the bake reports the file
        h.update(b"<not a regular file>")
        return
    try:
        with open(p, "rb") as f:
            while chunk := f.read(_CHUNK):
                h.update(chunk)
                if scanner is not None:
                    scanner.feed(chunk)
    except OSError:
        h.update(b"<unreadable>")  # the bake will report it; the hash just has to differ


def _clean_entry(entry, out: Path):
    """An asset entry as read from disk, or None when its shape is wrong; outputs outside OUT dropped."""
    if not isinstance(entry, dict) or not isinstance(entry.get("inputs", {}), dict):
        return None
    if not all(isinstance(v, dict) for v in entry.get("inputs", {}).values()):
        return None
    if not isinstance(entry.get("settings", {}), dict) or not isinstance(entry.get("outputs", []), list):
        return None
    entry = dict(entry)
    entry["outputs"] = [o for o in entry.get("outputs", []) if inside(out, o) is not None]
    return entry


class State:
    def __init__(self, out):
        self.path = Path(out) / STATE_NAME
        self.assets: dict = {}
        self.problem = None  # why the file on disk was ignored, if it was
        if not self.path.exists():
            return
        try:
            data = json.loads(self.path.read_bytes().decode("utf-8"))
        except (OSError, ValueError) as exc:
            self.problem = f"{self.path}: unreadable batch state ignored, every asset rebakes ({exc})"
            return
        if not isinstance(data, dict) or data.get("format") != FORMAT or not isinstance(data.get("assets"), dict):
            self.problem = f"{self.path}: batch state of an unknown shape ignored, every asset rebakes"
            return
        for aid, entry in data["assets"].items():
            clean = _clean_entry(entry, Path(out))
            if clean is not None:
                self.assets[str(aid)] = clean

    def inputs(self, aid: str, files: dict, root: Path) -> dict:
        """{role: {path, sha256, size, mtime_ns}} for the files of one asset, hashed by content."""
        out = {}
        for role, path in files.items():
            if path is None:
                continue
            st = path.stat()
            out[role] = {"path": path.relative_to(root).as_posix(), "sha256": file_digest(path),
                         "size": st.st_size, "mtime_ns": st.st_mtime_ns}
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
        missing = [f for f in prev.get("outputs", []) if not _is_output(out, f)]
        if missing or not prev.get("outputs"):
            return "bake", f"outputs missing: {', '.join(Path(m).name for m in missing[:3])}" + \
                (" ..." if len(missing) > 3 else "")
        return "skip", "unchanged"

    def record(self, aid: str, status: str, inputs: dict, key: dict, version: str, outputs=(), reason=None):
        """Remember the outcome of a bake; returns the outputs of the previous bake no longer written."""
        prev = self.assets.get(aid, {})
        stale = sorted(set(prev.get("outputs", [])) - set(outputs)) if status == "baked" else []
        stale = [s for s in stale if inside(self.path.parent, s) is not None]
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


def _is_output(out: Path, rel) -> bool:
    path = inside(out, rel)
    return path is not None and path.is_file()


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
        path = inside(out, name)  # never outside OUT, whatever the state file said
        if path is None or not path.is_file() or path.is_symlink():
            continue
        try:
            os.unlink(path)
        except OSError:
            pass
