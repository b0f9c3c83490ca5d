"""Run bake tasks in isolated processes: locally, or as tasks on a Dask distributed cluster.

Contract
- A task is a plain dict (JSON-able, so it crosses process and machine
  boundaries): id, high, low, cage, out_dir, stem, settings (bake keyword
  arguments), threads (None: decide on the machine that runs it).
- ``bake_task(task) -> result`` bakes one asset and saves it; it never raises.
  The result dict: id, status ("baked" or "failed"), reason (the one-line
  message of a failure), timings_s, rays, samples, hit_fraction, coverage,
  warnings, outputs (file names), wall_s, pid, host, qa (the bake report's qa figures: always, the sheet
  and its renders only with qa = true).
- ``run_local(tasks, workers, on_result)``: a ProcessPoolExecutor with
  ``max_tasks_per_child=1`` (a fresh process per asset; "forkserver" with
  meshbake preloaded where available, else "spawn"). A worker that dies (a
  segfault, the OOM killer) breaks the pool: the asset it ran is recorded as
  "worker crashed (signal SIGSEGV)" and the others that the broken pool took
  down are run again in a fresh pool.
- ``run_dask(tasks, workers, scheduler, on_result)``: the same tasks on a Dask
  cluster (``scheduler`` address, or a LocalCluster of ``workers`` single-
  threaded worker processes for the run). Each task bakes in a subprocess of
  its Dask worker, so a crash fails that asset, not the worker. Paths must be
  the same on every machine. ``distributed`` is imported only here.
- ``on_result(task, result)`` is called in the calling thread as each
  task finishes. Both return {"executor", "workers", "processes"}.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from meshbake.core.errors import MeshbakeError, UsageError

_MAX_ATTEMPTS = 3  # times an asset may be taken down by another asset's crash before we give up on it
_RESULT_MARK = "MESHBAKE-BATCH-RESULT "


def cores() -> int:
    from meshbake.core.threads import default_threads

    return default_threads()


def _failed(task, reason, t0=None, **extra) -> dict:
    res = {"id": task["id"], "status": "failed", "reason": reason, "pid": os.getpid(),
           "host": socket.gethostname()}
    if t0 is not None:
        res["wall_s"] = round(time.perf_counter() - t0, 4)
    res.update(extra)
    return res


def bake_task(task: dict) -> dict:
    """Bake and save one asset; failures come back as a result, never as an exception."""
    t0 = time.perf_counter()
    try:
        return _bake_task(task, t0)
    except KeyboardInterrupt as exc:  # SIGTERM / SIGINT: .part files are gone by now; die by the signal
        from meshbake.core.signals import Terminated, die

        die(signal.SIGTERM if isinstance(exc, Terminated) else signal.SIGINT)
        raise


def _bake_task(task: dict, t0: float) -> dict:
    try:
        from meshbake import bake

        result = bake(task["high"], task["low"], cage=task.get("cage"), threads=task.get("threads"),
                      qa_figures=True, **task["settings"])  # batch reports always carry the QA figures
        files = result.save(task["out_dir"], task["stem"])
        r = result.report
    except MemoryError:
        return _failed(task, "out of memory (try a smaller size or fewer samples)", t0)
    except MeshbakeError as exc:
        return _failed(task, " ".join(str(exc).split()), t0)
    except Exception as exc:  # a bug or an unforeseen input: one line, like the CLI
        return _failed(task, f"internal error: {type(exc).__name__}: {' '.join(str(exc).split())}", t0)
    return {"id": task["id"], "status": "baked", "reason": None, "timings_s": r["timings_s"],
            "rays": int(r["rays"]), "samples": int(r.get("samples", 0)), "hit_fraction": float(r["hit_fraction"]),
            "coverage": float(r["coverage"]), "warnings": list(r["warnings"]),
            "outputs": sorted(p.name for p in files.values()), "wall_s": round(time.perf_counter() - t0, 4),
            "pid": os.getpid(), "host": socket.gethostname(), "qa": r["qa"],
            **({"groups": r["groups"]} if "groups" in r else {})}


def crash_reason(exitcode: int) -> str:
    if exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = str(-exitcode)
        if name == "SIGKILL":
            return "worker killed (signal SIGKILL): out of memory?"
        return f"worker crashed (signal {name})"
    return f"worker exited with code {exitcode} before finishing"


# ---------------------------------------------------------------------------------------------------- local

_started = None  # in a worker: the queue telling the parent which process runs which asset


def _init_worker(queue):
    from meshbake.core.signals import install

    global _started
    _started = queue
    install()


def _pool_task(task: dict) -> dict:
    _started.put((task["id"], os.getpid()))
    return bake_task(task)


def _mp_context():
    import multiprocessing as mp

    if "forkserver" in mp.get_all_start_methods():
        ctx = mp.get_context("forkserver")
        # Imported once in the fork server, so each per-asset process starts in milliseconds, not seconds.
        ctx.set_forkserver_preload(["meshbake.baking.pipeline", "meshbake.batch.executors"])
        return ctx
    return mp.get_context("spawn")


def _stop(pool, procs) -> None:
    """Leave no worker behind: tell the pool to start nothing more (it replaces each worker that ends: one
    still starting when this process left would fail noisily, or bake on, holding our stdout), terminate the
    workers, wait for the pool's manager (after it no worker can appear), then terminate any that did."""
    pool.shutdown(wait=False, cancel_futures=True)
    for p in list(procs.values()):
        p.terminate()
    pool.shutdown(wait=True)
    for p in list(procs.values()):
        if p.is_alive():
            p.terminate()
        p.join(10)


def run_local(tasks, workers: int, on_result) -> dict:
    from meshbake.core.signals import deferred

    if sys.version_info < (3, 11):  # no max_tasks_per_child: one child interpreter per asset instead
        return _run_subprocesses(tasks, workers, on_result)
    queue, attempts, started = list(tasks), {}, 0
    while queue:
        ctx = _mp_context()
        news = ctx.SimpleQueue()
        pool = ProcessPoolExecutor(max_workers=max(1, min(workers, len(queue))), mp_context=ctx,
                                   max_tasks_per_child=1, initializer=_init_worker, initargs=(news,))
        # pid -> Process (private, but the only way to a dead worker's exit code); crashed ones stay in it.
        procs = getattr(pool, "_processes", None)
        procs = {} if procs is None else procs
        running, pids = {}, {}  # asset id -> Process, asset id -> pid
        futures, broken = {}, []
        try:  # submitting starts the workers: a Ctrl-C may land there too
            with deferred():  # a worker half started would fail noisily once this process has left
                futures.update({pool.submit(_pool_task, t): t for t in queue})
            queue = []
            pending = set(futures)
            while pending:
                done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
                started += _drain(news, procs, running, pids)
                for fut in done:
                    try:
                        on_result(futures[fut], fut.result())
                    except BrokenProcessPool:
                        broken.append(futures[fut])
        except BaseException:  # e.g. Ctrl-C: leave no worker behind
            _stop(pool, procs)
            raise
        pool.shutdown(wait=True)  # joins the workers, so their exit codes are known
        started += _drain(news, procs, running, pids)
        for task in broken:
            proc = running.get(task["id"]) or procs.get(pids.get(task["id"]))
            code = proc.exitcode if proc is not None else None
            # The pool SIGTERMs the survivors when one worker dies; those are victims, not culprits.
            if code not in (None, 0, -signal.SIGTERM):
                on_result(task, _failed(task, crash_reason(code), pid=proc.pid))
                continue
            attempts[task["id"]] = attempts.get(task["id"], 0) + 1
            if attempts[task["id"]] >= _MAX_ATTEMPTS:
                on_result(task, _failed(task, "worker crashed: the worker pool broke repeatedly while it ran"))
            else:
                queue.append(task)
    return {"executor": "local", "workers": workers, "processes": started}


def _run_subprocesses(tasks, workers: int, on_result) -> dict:
    from concurrent.futures import ThreadPoolExecutor, as_completed

    with ThreadPoolExecutor(max_workers=workers) as pool:  # threads only wait for their child processes
        futures = {pool.submit(run_in_subprocess, t): t for t in tasks}
        for fut in as_completed(futures):
            on_result(futures[fut], fut.result())
    return {"executor": "local", "workers": workers, "processes": len(futures)}


def _drain(news, procs, running, pids) -> int:
    """Read the workers' "started" messages; keep each asset's Process (finished ones leave ``procs``)."""
    n = 0
    while not news.empty():
        aid, pid = news.get()
        pids[aid] = pid
        if pid in procs:  # a replacement worker can report before the pool has filed it: matched again later
            running[aid] = procs[pid]
        n += 1
    return n


# ---------------------------------------------------------------------------------------------------- dask

def run_in_subprocess(task: dict) -> dict:
    """``bake_task`` in a child interpreter: a crash there fails one asset and nothing else."""
    t0 = time.perf_counter()
    code = "from meshbake.batch.executors import _child_main; _child_main()"
    try:
        proc = subprocess.run([sys.executable, "-c", code], input=json.dumps(task), capture_output=True, text=True)
    except OSError as exc:
        return _failed(task, f"could not start a worker process: {exc}", t0)
    for line in reversed(proc.stdout.splitlines()):
        if line.startswith(_RESULT_MARK):
            return json.loads(line[len(_RESULT_MARK):])
    if proc.returncode < 0:
        return _failed(task, crash_reason(proc.returncode), t0)
    last = (proc.stderr.strip().splitlines() or ["no message"])[-1]
    return _failed(task, f"worker exited with code {proc.returncode} and no result: {last}", t0)


def _child_main() -> None:
    from meshbake.core.signals import install

    install()
    task = json.loads(sys.stdin.read())
    out = sys.stdout
    sys.stdout = sys.stderr  # anything the bake prints must not mix with the result line
    from meshbake.baking.output import jsonable

    result = bake_task(task)
    out.write(_RESULT_MARK + json.dumps(result, default=jsonable) + "\n")
    out.flush()


def dask_task(task: dict, host_slots: dict) -> dict:
    """Runs on a Dask worker: share this machine's cores among the tasks running on it, then bake."""
    if task.get("threads") is None:
        slots = 1
        try:
            from distributed import get_worker
            from distributed.comm.addressing import get_address_host

            w = get_worker()
            slots = host_slots.get(get_address_host(w.address)) or w.state.nthreads
        except (ImportError, ValueError, AttributeError):
            pass
        task = dict(task, threads=max(1, cores() // max(1, slots)))
    return run_in_subprocess(task)


def run_dask(tasks, workers: int, scheduler: str | None, on_result) -> dict:
    try:
        import logging

        from distributed import Client, LocalCluster, as_completed
        from distributed.comm.addressing import get_address_host
    except ImportError:
        raise UsageError("--executor dask needs dask.distributed: pip install 'meshbake[dask]'") from None
    cluster = None
    try:
        if scheduler:
            client = Client(scheduler, timeout="30s")
        else:
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                                   silence_logs=logging.ERROR)
            client = Client(cluster)
    except (OSError, TimeoutError) as exc:
        if cluster is not None:
            cluster.close()
        raise MeshbakeError(f"could not reach the Dask scheduler {scheduler or '(local)'}: {exc}") from None
    try:
        info = client.scheduler_info().get("workers", {})
        host_slots = {}
        for addr, w in info.items():
            host = get_address_host(addr)
            host_slots[host] = host_slots.get(host, 0) + int(w.get("nthreads", 1))
        futures = {}
        for t in tasks:  # pure=False: a rerun must bake again, not reuse a cached result
            key = f"meshbake-{t['id']}-{time.time_ns()}"
            futures[client.submit(dask_task, t, host_slots, pure=False, key=key)] = t
        for fut in as_completed(list(futures)):
            task = futures[fut]
            try:
                res = fut.result()
            except Exception as exc:  # KilledWorker, a worker without meshbake, ...
                res = _failed(task, f"dask task failed: {type(exc).__name__}: {' '.join(str(exc).split())}")
            on_result(task, res)
        return {"executor": "dask", "workers": sum(host_slots.values()), "processes": len(futures),
                "scheduler": scheduler or "LocalCluster"}
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
