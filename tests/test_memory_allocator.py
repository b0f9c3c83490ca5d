"""keep_freed_memory (core/memory): glibc keeps freed memory for the bake's next temporaries, unless told not to."""

from __future__ import annotations

import os
import platform
import subprocess
import sys

import pytest

PROBE = "from meshbake.core.memory import keep_freed_memory as k; print(k(), k())"


def _run(env):
    out = subprocess.run([sys.executable, "-c", PROBE], env={**os.environ, **env}, capture_output=True,
                         text=True, check=True)
    return out.stdout.split()


@pytest.mark.skipif(platform.system() != "Linux" or platform.libc_ver()[0] != "glibc", reason="glibc only")
def test_glibc_keeps_freed_memory_once_per_process_and_the_variable_turns_it_off():
    assert _run({}) == ["True", "True"]  # the second call is the first's answer, not a second mallopt
    assert _run({"MESHBAKE_KEEP_MEMORY": "0"}) == ["False", "False"]
