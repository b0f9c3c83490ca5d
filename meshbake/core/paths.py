"""Path rules that keep meshbake to its own files.

Contract
- ``regular_file(path, what)`` -> ``Path``: the path of an input that is a
  regular file (symlinks followed), else ``InputError`` naming it: missing, a
  folder, or a FIFO / device / socket (reading those can block forever).
- ``check_outputs(outputs, inputs)``: ``UsageError`` when an output path is
  one of the inputs (same path, or the same file through a link), before any
  work is done. ``InputFiles(inputs).check(outputs)`` is the same check with
  the inputs looked up once (a batch checks every asset against all inputs:
  linear, not outputs x inputs).
- ``check_output_folder(folder)``: ``UsageError`` when it, or the nearest
  of its parents that exists, is not a folder (it could never be made).
- ``output_stem(stem)``: a file-name stem that cannot leave its folder
  (no separators, no "..", no NUL), else ``UsageError``.
- ``uri_file(folder, uri)`` -> ``Path | None``: a glTF buffer or image URI
  as a file beside ``folder``, or ``None`` when it is remote or absolute.
- ``inside(root, rel)`` -> ``Path | None``: ``root / rel`` when ``rel`` is a
  relative path that stays inside ``root``, else ``None`` (for paths read
  from files such as the batch state, which are not trusted).
"""

from __future__ import annotations

import os
import stat
from pathlib import Path, PurePosixPath

from .errors import InputError, UsageError

_KINDS = ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISSOCK, "a socket"))


def regular_file(path, what: str = "file") -> Path:
    path = Path(os.fspath(path))
    try:
        st = path.stat()
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror or type(exc).__name__})") from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError(f"{path}: is a folder, not a {what}")
    if not stat.S_ISREG(st.st_mode):
        kind = next((name for test, name in _KINDS if test(st.st_mode)), "not a regular file")
        raise InputError(f"{path}: is {kind}, not a {what} (only regular files are read)")
    return path


def is_regular(path) -> bool:
    try:
        return stat.S_ISREG(Path(path).stat().st_mode)
    except OSError:
        return False


def _identities(path: Path) -> list:
    """What makes two paths one file: the resolved path, and (device, inode) when it exists."""
    try:
        keys = [str(path.resolve())]
    except (OSError, RuntimeError):  # a symlink loop is no file to overwrite
        return []
    try:
        st = path.stat()
    except OSError:
        return keys
    return [*keys, (st.st_dev, st.st_ino)]


class InputFiles:
    """The inputs of a run, each looked up once: ``check(outputs)`` refuses an output that is one of them."""

    def __init__(self, inputs):
        self._by_identity = {}
        for p in inputs:
            if isinstance(p, (str, os.PathLike)):
                src = Path(os.fspath(p))
                for key in _identities(src):
                    self._by_identity.setdefault(key, src)

    def check(self, outputs) -> None:
        for out in outputs:
            out = Path(out)
            src = next((self._by_identity[k] for k in _identities(out) if k in self._by_identity), None)
            if src is not None:
                raise UsageError(f"{out}: this output would overwrite the input {src}; "
                                 "choose another output folder or name")


def check_outputs(outputs, inputs) -> None:
    """Refuse to write any of ``outputs`` over one of ``inputs`` (paths; None entries are skipped)."""
    InputFiles(inputs).check(outputs)


def check_output_folder(folder) -> None:
    """Before any work: ``folder`` must be a folder or not exist yet."""
    folder = Path(os.fspath(folder))
    if folder.exists() and not folder.is_dir():
        raise UsageError(f"{folder}: exists and is not a folder (-o takes an output folder)")
    parent = next((p for p in folder.parents if p.exists()), None)
    if parent is not None and not parent.is_dir():
        raise UsageError(f"{folder}: cannot be made, {parent} exists and is not a folder "
                         "(-o takes an output folder)")


def output_stem(stem) -> str:
    if not isinstance(stem, str) or not stem or stem in (".", "..") or any(c in stem for c in "/\\\0") \
            or os.path.isabs(stem):
        raise UsageError(f"output stem {stem!r} must be a plain file name (no folders, '..' or NUL)")
    return stem


def uri_file(folder, uri: str) -> Path | None:
    """The file a glTF URI names beside ``folder``, or None unless it is a plain relative path
    (no scheme such as file: or http:, not absolute, also not once percent-decoded)."""
    from urllib.parse import unquote, urlparse

    path = unquote(uri)
    if urlparse(uri).scheme or uri.startswith(("/", "\\")) or os.path.isabs(path) or path.startswith("\\"):
        return None
    return Path(folder) / path


def inside(root, rel) -> Path | None:
    if not isinstance(rel, str) or not rel or "\0" in rel or "\\" in rel:
        return None
    p = PurePosixPath(rel)
    if p.is_absolute() or ".." in p.parts or os.path.isabs(rel):
        return None
    root = Path(root)
    full = root / p
    try:  # a symlinked folder inside root could still point out of it
        if not full.resolve().is_relative_to(root.resolve()):
            return None
    except OSError:
        return None
    return full
