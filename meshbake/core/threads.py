"""Threads: how many meshbake uses by default (the cores this process may run on), and waiting for work
on a pool so that the main thread still handles Ctrl-C and SIGTERM at once (it does so only when it wakes;
a blocking wait on a long cast would hold a scheduler's SIGTERM back until the cast ends)."""

from __future__ import annotations

import os


def default_threads() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


POLL_S = 0.1  # how often a waiting main thread wakes


def in_order(futures):
    """The results of ``futures`` in order, waking every ``POLL_S``."""
    from concurrent.futures import TimeoutError as WaitedTooLong

    for future in futures:
        while True:
            try:
                yield future.result(timeout=POLL_S)
                break
            except WaitedTooLong:
                continue


def wait_all(futures) -> None:
    """Wait for every future, waking every ``POLL_S``; the first error is raised."""
    for _ in in_order(futures):
        pass
