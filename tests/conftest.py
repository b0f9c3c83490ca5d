"""Shared fixtures. Shared functions live in helpers.py (the CLI) and analytic.py (meshes with known answers).

meshbake_cli installs its own SIGINT/SIGTERM handlers when imported and main() installs more: both are
put back here so Ctrl-C still stops pytest.
"""

from __future__ import annotations

import pytest
from helpers import kept_signal_handlers

with kept_signal_handlers():
    import meshbake_cli  # noqa: F401


@pytest.fixture(autouse=True)
def _signal_handlers_restored():
    with kept_signal_handlers():
        yield
