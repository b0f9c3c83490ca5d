"""SIGTERM handled like Ctrl-C, so a farm scheduler's stop cleans up as an interrupt does.

Contract
- ``Terminated`` is a ``KeyboardInterrupt``: every ``except KeyboardInterrupt``
  / ``BaseException`` clean-up (temporary ``.part`` files, worker processes)
  runs for it too.
- ``install()`` (main thread only): SIGTERM raises ``Terminated``.
- ``die(signum)``: end this process by ``signum`` with the default action, so
  a parent sees the signal in the exit status (used by worker processes after
  their clean-up has run).
- ``with deferred():`` a Ctrl-C or SIGTERM inside the block is only noted, and
  raised when the block ends (for steps that must not stop half-way, such as
  starting worker processes). Main thread only; elsewhere it does nothing.
"""

from __future__ import annotations

import contextlib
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


@contextlib.contextmanager
def deferred():
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []
    held = (signal.SIGINT, signal.SIGTERM)
    old = {s: signal.signal(s, lambda signum, frame: caught.append(signum)) for s in held}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
    if caught:
        raise Terminated() if caught[0] == signal.SIGTERM else KeyboardInterrupt()
