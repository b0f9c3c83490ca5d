"""Shared fixtures. Shared functions live in helpers.py (the CLI), analytic.py (meshes with known answers) and
figures.py (a denoised map against a reference).

meshbake_cli installs its own SIGINT/SIGTERM handlers when imported and main() installs more: both are
put back here so Ctrl-C still stops pytest.
"""

from __future__ import annotations

import os
import textwrap

import pytest
from helpers import kept_signal_handlers

with kept_signal_handlers():
    import meshbake_cli  # noqa: F401


@pytest.fixture(autouse=True)
def _signal_handlers_restored():
    with kept_signal_handlers():
        yield


@pytest.fixture
def child_patch(tmp_path):
    """``child_patch(code) -> env``: child Python processes started with ``env`` run ``code`` first.

    The code goes into a ``sitecustomize.py`` put first on the child's PYTHONPATH, so a test can
    monkeypatch a CLI run, a batch worker or the xatlas child without any hook in shipped code.
    """

    def patch(code: str) -> dict:
        site = tmp_path / "child_site"
        site.mkdir(exist_ok=True)
        (site / "sitecustomize.py").write_text(textwrap.dedent(code))
        path = os.pathsep.join(p for p in (str(site), os.environ.get("PYTHONPATH")) if p)
        return {"PYTHONPATH": path}

    return patch


SEGFAULT = "import os, signal; os.kill(os.getpid(), signal.SIGSEGV)"  # dies as xatlas 0.0.11 can


@pytest.fixture
def xatlas_crashes(monkeypatch):
    """In this process, the xatlas child (``meshbake.mesh.uv_unwrap.WORKER``) dies by SIGSEGV."""
    from meshbake.mesh import uv_unwrap

    monkeypatch.setattr(uv_unwrap, "WORKER", SEGFAULT)


@pytest.fixture
def xatlas_crashes_env(child_patch):
    """The env of a ``meshbake`` subprocess whose xatlas child dies by SIGSEGV."""
    return child_patch(f"import meshbake.mesh.uv_unwrap\nmeshbake.mesh.uv_unwrap.WORKER = {SEGFAULT!r}\n")


@pytest.fixture
def batch_in_process(monkeypatch):
    """``batch.run``'s local executor bakes each task in this process, one after another.

    For tests that judge planning, the state file, the report or stale-output removal (all in the calling
    process): a worker pool costs about 1.5 s a run here. Tests of the worker pool itself (crashes, signals,
    ``processes`` counts) must not use it.
    """
    from meshbake.batch import executors

    def run_local(tasks, workers, on_result):
        for task in tasks:
            on_result(task, executors.bake_task(task))
        return {"executor": "local", "workers": workers, "processes": len(tasks)}

    monkeypatch.setattr(executors, "run_local", run_local)
