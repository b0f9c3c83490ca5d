"""Write files so that an interrupted run never leaves a half-written output.

Every output goes to a hidden temporary name in the same folder and is renamed
into place only once it is complete (rename is atomic on one file system).
The file gets the permissions any new file of this process would get (0666
less the umask), not mkstemp's private 0600, so the rest of a farm can read it.
An ``OSError`` (a read-only or full file system, a file where a folder should
be) becomes a one-line ``MeshbakeError`` naming the path and the cause.
"""

from __future__ import annotations

import os
import tempfile
import threading
from pathlib import Path

from .errors import MeshbakeError

_umask_lock = threading.Lock()
_mode = None


def _file_mode() -> int:
    """0666 & ~umask, read once (os.umask can only be read by setting it)."""
    global _mode
    if _mode is None:
        with _umask_lock:
            mask = os.umask(0o022)
            os.umask(mask)
            _mode = 0o666 & ~mask
    return _mode


def os_error(path, exc: OSError) -> MeshbakeError:
    """A one-line error naming ``path`` and why the system refused it."""
    cause = exc.strerror or type(exc).__name__
    return MeshbakeError(f"{path}: cannot write ({cause})")


def ensure_folder(folder) -> Path:
    """Create ``folder`` (and parents); a clear error when a file is in the way or it cannot be made."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise MeshbakeError(f"{folder}: exists and is not a folder (give an output folder)")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise MeshbakeError(f"{folder}: a file is in the way of this output folder") from None
    except OSError as exc:
        raise os_error(folder, exc) from None
    return folder


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file and an atomic rename."""
    path = Path(path)
    ensure_folder(path.parent)
    if path.is_dir():
        raise MeshbakeError(f"{path}: is a folder, cannot write a file there")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    except OSError as exc:
        raise os_error(path, exc) from None
    try:
        with os.fdopen(fd, "wb") as f:
            os.fchmod(f.fileno(), _file_mode())
            f.write(data)
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError):
            raise os_error(path, exc) from None
        raise
    return path


def write_text(path: str | os.PathLike, text: str) -> Path:
    return write_bytes(path, text.encode("utf-8"))
