"""Threads: how many meshbake uses by default (the cores this process may run on), and using a pool from the
main thread so that Ctrl-C and SIGTERM are handled within ``POLL_S`` and never inside the pool's own locks.

A signal's handler raises in the main thread between any two bytecodes, also inside ``threading``'s
primitives that a pool's ``submit``, ``shutdown`` and a future's ``result`` take: raised after a lock is
acquired but before its ``with`` block is entered, the lock stays held, and the pool's threads wait on it for
ever (a bake SIGTERMed while submitting its bands hung, its workers stuck in ``Semaphore.release``). So every
main-thread call into a pool here runs with the signals held back (``meshbake.core.signals.deferred``),
and they are raised between calls: ``submit_all``, ``in_order`` / ``wait_all`` (a wait of at most
``POLL_S`` at a time), ``each`` (a function over items on a pool), ``close``, ``Ahead`` (work started ahead, not waited for)."""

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


class Ahead:
    """Work started ahead: ``tasks`` (callables) run on up to ``threads`` threads of their own, not waited for;
    ``help()`` runs in the calling thread whatever none of them has started yet, so a caller that needs the
    results does not sit idle while they are still queued. Results and errors are dropped: a task is work
    done ahead, which its user redoes, or waits for, under its own lock."""

    def __init__(self, tasks, threads: int):
        import collections
        import threading

        from .signals import deferred

        self._tasks = collections.deque(tasks)
        with deferred():  # a thread's start waits on a lock: never left held by a signal
            for _ in range(max(0, min(threads, len(self._tasks)))):
                threading.Thread(target=self.help, name="meshbake-ahead").start()

    def help(self) -> None:
        while True:
            try:
                task = self._tasks.popleft()  # atomic: each task runs once
            except IndexError:
                return
            try:
                task()
            except Exception:  # noqa: BLE001 - its user meets the error again, in its turn
                pass


def each(fn, items, threads: int) -> list:
    """``[fn(item) for item in items]``, on up to ``threads`` threads of a pool (in the calling thread for one),
    the results in order; the first error is raised."""
    items = list(items)
    workers = min(len(items), max(1, threads))
    if workers <= 1:
        return [fn(item) for item in items]
    from concurrent.futures import ThreadPoolExecutor

    pool = ThreadPoolExecutor(workers)
    try:
        return list(in_order(submit_all(pool, fn, items)))
    finally:
        close(pool)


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
