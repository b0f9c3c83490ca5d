"""Threads: how many meshbake uses by default (the cores this process may run on), and using a pool from the
main thread so that Ctrl-C and SIGTERM are handled within ``POLL_S`` and never inside the pool's own locks.

A signal's handler raises in the main thread between any two bytecodes, also inside ``threading``'s
primitives that a pool's ``submit``, ``shutdown`` and a future's ``result`` take: raised after a lock is
acquired but before its ``with`` block is entered, the lock stays held, and the pool's threads wait on it for
ever (a bake SIGTERMed while submitting its bands hung, its workers stuck in ``Semaphore.release``). So every
main-thread call into a pool here runs with the signals held back (``meshbake.core.signals.deferred``),
and they are raised between calls: ``submit_all``, ``in_order`` / ``wait_all`` (a wait of at most
``POLL_S`` at a time), ``close``, ``in_background`` (work started ahead, not waited for)."""

from __future__ import annotations

import os


def default_threads() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


POLL_S = 0.1  # how often a waiting main thread wakes


def submit_all(pool, fn, items) -> list:
    """``[pool.submit(fn, item) for item in items]``, the signals held back until all are in."""
    from .signals import deferred

    with deferred():
        return [pool.submit(fn, item) for item in items]


def in_background(tasks, threads: int) -> None:
    """Run ``tasks`` (callables) on up to ``threads`` threads without waiting for them; their results and
    errors are dropped (a task is work done ahead, which its user redoes, or waits for, under its own lock)."""
    from concurrent.futures import ThreadPoolExecutor

    from .signals import deferred

    tasks = list(tasks)
    if not tasks:
        return
    with deferred():
        pool = ThreadPoolExecutor(max_workers=max(1, min(threads, len(tasks))), thread_name_prefix="meshbake-ahead")
        for task in tasks:
            pool.submit(task)
        pool.shutdown(wait=False)


def close(pool) -> None:
    """Shut ``pool`` down, dropping work not yet started and waiting for the running; the signals held back."""
    from .signals import deferred

    with deferred():
        pool.shutdown(wait=True, cancel_futures=True)


def in_order(futures):
    """The results of ``futures`` in order, waking every ``POLL_S`` (a signal is raised when it wakes)."""
    from concurrent.futures import TimeoutError as WaitedTooLong

    from .signals import deferred

    for future in futures:
        while True:
            with deferred():
                try:
                    value = future.result(timeout=POLL_S)
                except WaitedTooLong:
                    continue
            yield value
            break


def wait_all(futures) -> None:
    """Wait for every future, waking every ``POLL_S``; the first error is raised."""
    for _ in in_order(futures):
        pass
