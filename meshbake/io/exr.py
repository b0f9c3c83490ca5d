"""32-bit float OpenEXR output for ``--format exr`` (the optional ``openexr`` package).

Contract
- ``require()``: the ``OpenEXR`` module, or a one-line ``MeshbakeError``
  telling how to install it (``pip install 'meshbake[exr]'``).
- ``encode_exr(values, text=None) -> bytes``: an (H, W) array as one FLOAT
  channel "Y", (H, W, 3) as "R", "G", "B" (row 0 = the top); the values as
  given (float32: object units, 1/units, unit vectors...), ZIP compressed,
  scanlines; ``text`` {key: str} as string attributes of the header.
- ``read_exr(path) -> (array, header)``: the inverse, for tests and tools.
"""

from __future__ import annotations

import os
import tempfile

import numpy as np

from meshbake.core.errors import MeshbakeError

INSTALL = "pip install 'meshbake[exr]' (or: pip install openexr)"


def require():
    try:
        import OpenEXR
    except ImportError:
        raise MeshbakeError(f"--format exr needs the openexr package, which is not installed: {INSTALL}") from None
    return OpenEXR


def encode_exr(values, text: dict | None = None) -> bytes:
    exr = require()
    a = np.ascontiguousarray(values, dtype=np.float32)
    if a.ndim not in (2, 3) or (a.ndim == 3 and a.shape[2] not in (3, 4)):
        raise ValueError(f"EXR maps are (H, W), (H, W, 3) or (H, W, 4), got {a.shape}")
    if not np.isfinite(a).all():
        raise MeshbakeError("refusing to write NaN or infinite values to an EXR map")
    header = {"compression": exr.ZIP_COMPRESSION, "type": exr.scanlineimage, **(text or {})}
    name = "Y" if a.ndim == 2 else ("RGB" if a.shape[2] == 3 else "RGBA")
    # The bindings write to a path only: through a private temporary file, then
    # meshbake.core.atomic puts the bytes in place.
    with tempfile.TemporaryDirectory(prefix="meshbake-exr-") as tmp:
        path = os.path.join(tmp, "map.exr")
        with exr.File(header, {name: a}) as f:
            f.write(path)
        with open(path, "rb") as fh:
            return fh.read()


def read_exr(path):
    exr = require()
    with exr.File(str(path)) as f:
        channels = f.channels()
        header = dict(f.header())
        key = next(iter(channels))
        return np.array(channels[key].pixels), header
