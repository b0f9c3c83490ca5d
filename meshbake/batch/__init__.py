"""Batch baking of asset folders, on one machine or a Dask cluster.

Contract
- ``plan(assets, out, config=None, options=None, patterns=None, force=False)
  -> Plan``: discovers every NAME_high / NAME_low (/ NAME_cage) pair under
  ``assets`` (``discover``), works out each asset's settings (``config``:
  meshbake.toml files, nearer wins, then ``options`` as command-line
  overrides), hashes its inputs and decides from ``OUT``'s state whether it
  must be baked and why (``state``). A ``Plan`` is a list of ``Job`` (one per
  complete asset, ``action`` "bake" or "skip" with its ``reason``) with
  ``problems``: the unpaired files and invalid assets, reported, never
  dropped. Where ``auto_low = N`` is set, an asset with only a high file is
  a job too: its low is the high decimated to N triangles, saved with the
  maps as ``{name}_low.obj``. Nothing is written. ``UsageError`` for bad
  settings (naming the file and key), ``InputError`` when ``assets`` is not
  a folder or holds no asset at all.
- ``run(jobs, executor="local", workers=None, scheduler=None, progress=False)
  -> dict``: bakes the jobs whose action is "bake", each in its own process
  (``executors``; ``workers`` defaults to all cores and each bake gets
  ``cores // workers`` threads unless ``threads`` is set), updates the state
  after every asset, writes ``OUT/batch_report.json`` and returns that
  report (``report``). A failed or crashed asset is recorded and the others
  go on; nothing is raised for it: check ``report["counts"]["failed"]``.
- Outputs mirror the tree: ``ASSETS/props/rock_high.obj`` bakes into
  ``OUT/props/rock_*`` (the files of ``BakeResult.save``).

May import everything below it (meshbake.baking and what it imports); nothing imports batch
but the CLI.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

from meshbake.core import validate
from meshbake.core.errors import InputError, UsageError
from meshbake.core.paths import InputFiles

from . import report as _report
from .config import AUTO_LOW, Config, settings_key
from .discover import Discovery, Found, discover, lone_high_problem
from .state import State, remove_stale

__all__ = ["plan", "run", "Job", "Plan", "discover", "Found", "Discovery"]

EXECUTORS = ("local", "dask")


@dataclass
class Job:
    """One asset of a batch and what to do with it."""

    id: str  # "folder/name", POSIX, relative to the assets root
    name: str
    folder: str
    high: Path
    low: Path | None  # None: decimated from the high (settings["decimate"])
    cage: Path | None
    out_dir: Path  # OUT/folder
    stem: str  # output files are out_dir/{stem}_*
    settings: dict  # normalised bake options (meshbake.baking.pipeline.make_settings(...).as_dict())
    action: str  # "bake" or "skip"
    reason: str  # why ("new", "low changed", "settings changed: size", "unchanged", ...)
    root: Path = Path(".")
    out: Path = Path(".")
    inputs: dict = field(default_factory=dict)  # role -> {path, sha256, ...}
    config_files: list = field(default_factory=list)

    def rel(self, role: str) -> str | None:
        path = getattr(self, role)
        return path.relative_to(self.root).as_posix() if path is not None else None

    def task(self, threads: int | None = None) -> dict:
        """The JSON-able description a worker process (or Dask worker) bakes from."""
        settings = {k: v for k, v in self.settings.items() if k != "threads"}
        return {"id": self.id, "high": str(self.high), "low": str(self.low) if self.low else None,
                "cage": str(self.cage) if self.cage else None, "out_dir": str(self.out_dir), "stem": self.stem,
                "settings": settings, "threads": self.settings.get("threads") or threads}


class Plan(list):
    """The jobs of a batch, plus ``problems`` (unpaired / invalid assets), ``root``, ``out``, ``state``."""

    def __init__(self, jobs, problems, root, out, state, seconds):
        super().__init__(jobs)
        self.problems, self.root, self.out, self.state, self.seconds = problems, root, out, state, seconds
        self.warnings = []  # e.g. a state file that had to be ignored


def plan(assets, out, *, config=None, options: dict | None = None, patterns: dict | None = None,
         force: bool = False) -> Plan:
    from meshbake.core.version import __version__

    t0 = time.perf_counter()
    for name, value in (("assets", assets), ("out", out)):
        if not isinstance(value, (str, os.PathLike)):
            raise UsageError(f"{name} must be a folder path, got {type(value).__name__}")
    if not isinstance(force, bool):
        raise UsageError(f"force must be True or False, got {force!r}")
    root, out = Path(assets).resolve(), Path(out).resolve()
    if not root.is_dir():
        raise InputError(f"{assets}: no such folder" if not root.exists() else f"{assets}: is not a folder")
    cfg = Config(root, config=config, overrides=options, patterns=patterns)
    found = discover(root, cfg.patterns, exclude=[out], lone_highs=True)
    if not found.assets and not found.problems:
        p = cfg.patterns
        raise InputError(f"{assets}: no assets found (no {p['high']}.EXT / {p['low']}.EXT mesh pairs)")
    state = State(out)
    jobs, problems = [], list(found.problems)
    every_input = InputFiles(p for f in found.assets for p in (f.high, f.low, f.cage) if p is not None)
    for f in found.assets:
        settings, used = cfg.settings_for(f.folder)
        auto_low = settings.pop(AUTO_LOW, None)
        if f.low is None and auto_low is None:
            problems.append(lone_high_problem(root, f, cfg.patterns))
            continue
        if f.low is None:
            settings["decimate"] = auto_low
        if not f.folder and f"{f.name}_report.json".lower() == _report.REPORT_NAME:
            problems.append({"id": f.asset_id, "status": "failed", "files": [f.low.name, f.high.name],
                             "reason": f"its report would overwrite OUT/{_report.REPORT_NAME}: rename it"})
            continue
        clash = _overwrites_input(out / f.folder if f.folder else out, f.name, settings, every_input)
        if clash:
            problems.append({"id": f.asset_id, "status": "failed", "files": [f.low.name, f.high.name],
                             "reason": clash})
            continue
        try:
            inputs = state.inputs(f.asset_id, {"high": f.high, "low": f.low, "cage": f.cage}, root)
        except OSError as exc:  # vanished or unreadable since discovery
            problems.append({"id": f.asset_id, "status": "failed", "files": [], "reason": f"{exc.filename}: "
                             f"{exc.strerror}"})
            continue
        out_dir = out / f.folder if f.folder else out
        action, reason = state.decide(f.asset_id, inputs, settings_key(settings), __version__, out, force)
        jobs.append(Job(f.asset_id, f.name, f.folder, f.high, f.low, f.cage, out_dir, f.name, settings, action,
                        reason, root=root, out=out, inputs=inputs, config_files=used))
    the_plan = Plan(jobs, problems, root, out, state, time.perf_counter() - t0)
    the_plan.warnings = [state.problem] if state.problem else []
    return the_plan


def _overwrites_input(out_dir: Path, stem: str, settings: dict, inputs: InputFiles) -> str | None:
    """Why this asset's outputs would overwrite an input of the batch, or None."""
    from meshbake.baking.options import OPTIONS
    from meshbake.baking.output import output_files
    from meshbake.baking.settings import BakeSettings

    bake_settings = BakeSettings(**{k: v for k, v in settings.items() if k in OPTIONS})  # packs, DDS: its files
    try:
        inputs.check(output_files(out_dir, stem, settings["maps"], settings.get("format", "png"),
                                  settings.get("qa", False), bake_settings).values())
    except UsageError as exc:
        return str(exc)
    return None


def run(jobs, executor: str = "local", *, workers: int | None = None, scheduler: str | None = None,
        progress: bool = False) -> dict:
    from meshbake.core.version import __version__

    from . import executors

    if executor not in EXECUTORS:
        raise UsageError(f"executor must be local or dask, got {executor!r}")
    if workers is not None:
        validate.integer("--jobs", workers, 1)
    if scheduler and executor != "dask":
        raise UsageError("a scheduler address needs the dask executor (--executor dask)")
    started = time.time()
    t0 = time.perf_counter()
    the_plan = jobs if isinstance(jobs, Plan) else None
    problems = the_plan.problems if the_plan is not None else []
    jobs = list(jobs)
    outs = {j.out for j in jobs} | ({the_plan.out} if the_plan is not None else set())
    if len(outs) > 1:
        raise UsageError("run(): all jobs must come from one plan (one output folder)")
    out = outs.pop() if outs else None
    state = the_plan.state if the_plan is not None else State(out) if out is not None else None
    by_id = {j.id: j for j in jobs}
    todo = [j for j in jobs if j.action == "bake"]
    n_workers = max(1, min(workers or executors.cores(), len(todo) or 1))
    threads = max(1, executors.cores() // n_workers)
    entries = [_report.entry(j, "skipped", j.reason, outputs=state.assets.get(j.id, {}).get("outputs", []))
               for j in jobs if j.action == "skip"]
    entries += [_report.problem_entry(p) for p in problems]
    prog = _report.Progress(len(jobs), len(jobs) - len(todo), progress)
    if todo:
        where = f"dask scheduler {scheduler}" if scheduler else f"{executor}, workers: {n_workers}"
        prog.log(f"meshbake: {len(todo)} of {len(jobs)} assets to bake ({where})")
    for p in problems:
        prog.log(f"meshbake: {p['status']} {p['id']}: {p['reason']}")
    batch_warnings = list(getattr(the_plan, "warnings", []))
    for w in batch_warnings:
        prog.log(f"meshbake: warning: {w}")

    def on_result(task, res):
        job = by_id[task["id"]]
        outputs = [f"{job.folder}/{n}" if job.folder else n for n in res.get("outputs", [])]
        stale = state.record(job.id, res["status"], job.inputs, settings_key(job.settings), __version__, outputs,
                             res.get("reason"))
        state.save()  # after every asset: an interrupted batch resumes where it stopped
        remove_stale(out, stale)
        reason = job.reason if res["status"] == "baked" else res["reason"]
        entries.append(_report.entry(job, res["status"], reason, res, outputs))
        prog.update(job.id, res["status"], res.get("reason"), res.get("wall_s"))

    info = {"executor": executor, "workers": n_workers if todo else 0, "processes": 0}
    try:
        if todo and executor == "local":
            info = executors.run_local([j.task(threads) for j in todo], n_workers, on_result)
        elif todo:
            info = executors.run_dask([j.task() for j in todo], n_workers, scheduler, on_result)
    finally:
        prog.close()
    bake_s = time.perf_counter() - t0
    plan_s = getattr(the_plan, "seconds", 0.0)
    root = the_plan.root if the_plan is not None else jobs[0].root if jobs else None
    rep = _report.build(entries, root, out, info, started,
                        {"plan": plan_s, "bake": bake_s, "total": plan_s + bake_s})
    rep["warnings"] = batch_warnings
    if out is not None:
        _report.write(out, rep)
    return rep

