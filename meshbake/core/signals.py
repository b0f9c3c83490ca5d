"""SIGTERM handled like Ctrl-C, so a farm scheduler's stop cleans up as an interrupt does.

Contract
- ``Terminated`` is a ``KeyboardInterrupt``: every ``except KeyboardInterrupt``
  / ``BaseException`` clean-up (temporary ``.part`` files, worker processes)
  runs for it too.
- ``install()`` (main thread only): SIGTERM raises ``Terminated``.
- ``die(signum)``: end this process by ``signum`` with the default action, so
  a parent sees the signal in the exit status (used by worker processes after
  their clean-up has run).
"""

from __future__ import annotations

import os
import signal
import threading


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived."""


def _raise(signum, frame):
    raise Terminated()


def install() -> None:
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _raise)


def die(signum: int = signal.SIGTERM) -> None:
    signal.signal(signum, signal.SIG_DFL)
    os.kill(os.getpid(), signum)
