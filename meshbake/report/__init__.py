"""HTML reports: static pages of a bake or batch output folder, opened straight from the file system.

``report(out_dir, high_limit=200000) -> Path`` writes ``OUT/index.html`` (see :mod:`meshbake.report.page`):
per bake its maps, figures, QA and a three.js view of the low with its maps beside the high; per batch a
sortable table of the assets linking to their pages. Offline: three.js r147 (MIT, ``vendor/LICENSE``) is
vendored in ``vendor/`` and copied into ``OUT``; nothing is fetched from the network or by ``fetch``.

The package is callable (``meshbake.report(out)`` works whether ``meshbake.report`` resolves to this package
or to the function). May import: every package below it (core, mesh, io, remesh, height, preview, maps,
baking, batch); nothing imports it but the CLI and ``meshbake``.
"""

from __future__ import annotations

import sys
import types


def report(out_dir, high_limit: int | None = None):
    """Write ``out_dir/index.html`` (and the pages and scripts it loads); returns its path."""
    from meshbake.core import validate

    from .page import HIGH_LIMIT, write

    if high_limit is not None:
        validate.integer("high_limit", high_limit, 1)
    return write(out_dir, HIGH_LIMIT if high_limit is None else high_limit)


class _CallablePackage(types.ModuleType):
    def __call__(self, out_dir, high_limit: int | None = None):
        return report(out_dir, high_limit)


sys.modules[__name__].__class__ = _CallablePackage
__all__ = ["report"]
