"""Every benchmark script imports (by path, as a module, not as ``__main__``), so one whose imports went
stale (a renamed or removed name, a private one) fails the suite rather than the next person who runs it.

Importing must not run it: argument parsing is made to fail during the import, and each script keeps its
work behind ``main`` / ``if __name__ == "__main__"``. ``blender_bake.py`` runs inside Blender (bpy): skipped.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"
NEEDS_BLENDER = {"blender_bake.py"}
SCRIPTS = sorted(p for p in BENCHMARKS.glob("*.py") if p.name not in NEEDS_BLENDER)


def test_the_scripts_are_found():
    assert len(SCRIPTS) >= 10 and BENCHMARKS / "bench_compress.py" in SCRIPTS


@pytest.mark.parametrize("path", SCRIPTS, ids=lambda p: p.stem)
def test_benchmark_imports_without_running(path, monkeypatch):
    def refuse(*_a, **_k):
        raise AssertionError(f"importing {path.name} parsed arguments: it ran")

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", refuse)
    monkeypatch.syspath_prepend(str(BENCHMARKS))  # scripts import their siblings (bench_bake) by name
    monkeypatch.setattr(sys, "path", list(sys.path))  # and some put tests/ on it: undone after
    spec = importlib.util.spec_from_file_location(f"_bench_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.__name__ != "__main__"
