"""meshbake's command-line front end (installed as the ``meshbake_cli`` package).

It parses arguments and calls the library; no algorithm lives here.
"""

import os as _os
import signal as _signal
import sys as _sys


def _interrupted_while_starting(signum, frame):
    # Ctrl-C while numpy, trimesh and Embree import: nothing is written yet, so leave at once,
    # quietly (main() puts Python's own handler back before any work starts).
    _sys.stderr.write("meshbake: interrupted\n" if signum == _signal.SIGINT else "meshbake: terminated\n")
    _sys.stderr.flush()
    _os._exit(130 if signum == _signal.SIGINT else 128 + signum)


for _sig in (_signal.SIGINT, _signal.SIGTERM):
    try:
        _signal.signal(_sig, _interrupted_while_starting)
    except (ValueError, OSError):  # not the main thread (imported by a test runner's worker thread)
        pass
