"""What a batch tells its user: progress while it runs, a summary table and ``batch_report.json``.

Contract
- ``Progress(total, skipped, enabled)``: with ``enabled`` and stderr a
  terminal, one tqdm bar over all assets (skipped ones count as done from the
  start, so the ETA is from the assets really baked) with done / failed /
  skipped counts; failures are also printed above it. When stderr is not a
  terminal (a build farm's log), one plain line per finished asset with the
  count so far and an ETA instead. Disabled: silent.
- ``entry(...)`` builds one asset's record; ``build(...)`` the whole report:
  meshbake version, folders, executor, workers, start and end times,
  timings_s (plan, bake, total), counts (total, baked, failed, skipped,
  unpaired) and assets (sorted by id), each with id, status ("baked",
  "failed", "skipped", "unpaired"), reason (why it was baked, the error, or
  why it was skipped), input files, outputs, timings_s, wall_s, rays,
  samples, hit_fraction, coverage, warnings, settings, qa (the bake QA figures, always; the
  sheet and the rendered error only with --qa) (and groups: the
  bake groups of an asset whose parts matched by name, as in its report).
- ``write(out, report)`` writes ``OUT/batch_report.json`` atomically.
- ``summary_table(report)`` and ``plan_table(plan)`` are plain-text tables.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from meshbake.core.atomic import write_text

REPORT_NAME = "batch_report.json"
STATUSES = ("baked", "failed", "skipped", "unpaired")


class Progress:
    def __init__(self, total: int, skipped: int, enabled: bool):
        self.total, self.skipped, self.done, self.failed = total, skipped, 0, 0
        self.start = time.perf_counter()
        self.mode = None if not enabled else ("bar" if sys.stderr.isatty() else "log")
        self.bar = None
        if self.mode == "bar":
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=skipped, unit="asset", desc="baking", file=sys.stderr,
                            dynamic_ncols=True, leave=False)
            self._postfix()

    def log(self, message: str) -> None:
        if self.bar is not None:
            self.bar.write(message, file=sys.stderr)
        elif self.mode == "log":
            print(message, file=sys.stderr, flush=True)

    def _postfix(self):
        self.bar.set_postfix_str(f"done {self.done}, failed {self.failed}, skipped {self.skipped}", refresh=False)

    def update(self, aid: str, status: str, reason: str | None, seconds: float | None) -> None:
        if status == "failed":
            self.failed += 1
        else:
            self.done += 1
        if self.bar is not None:
            self._postfix()
            self.bar.update(1)
            if status == "failed":
                self.log(f"meshbake: failed {aid}: {reason}")
        elif self.mode == "log":
            n = self.done + self.failed
            left = self.total - self.skipped - n
            eta = (time.perf_counter() - self.start) / n * left
            took = f" in {seconds:.2f} s" if seconds is not None else ""
            why = f": {reason}" if status == "failed" else ""
            self.log(f"meshbake: [{n + self.skipped}/{self.total}] {status} {aid}{took}{why} "
                     f"(done {self.done}, failed {self.failed}, skipped {self.skipped}, ETA {_duration(eta)})")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _duration(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60}:{s % 60:02d}"


def entry(job, status: str, reason: str | None, result: dict | None = None, outputs=()) -> dict:
    e = {"id": job.id, "folder": job.folder, "name": job.name, "status": status, "reason": reason,
         "high": job.rel("high"), "low": job.rel("low"), "cage": job.rel("cage"),
         "outputs": list(outputs), "settings": {k: v for k, v in job.settings.items() if k != "threads"},
         "config_files": list(job.config_files)}
    if status != "skipped":
        e["trigger"] = job.reason  # why it had to be baked (new, low changed, ...)
    if result is not None:
        for key in ("timings_s", "wall_s", "rays", "samples", "hit_fraction", "coverage", "warnings", "host",
                    "pid", "groups", "qa"):
            if key in result:
                e[key] = result[key]
    e.setdefault("warnings", [])
    return e


def problem_entry(problem: dict) -> dict:
    return {"id": problem["id"], "status": problem["status"], "reason": problem["reason"],
            "files": problem["files"], "outputs": [], "warnings": []}


def build(entries, root, out, info: dict, started: float, timings: dict) -> dict:
    from meshbake.core.version import __version__

    entries = sorted(entries, key=lambda e: e["id"])
    counts = {"total": len(entries)} | {s: sum(e["status"] == s for e in entries) for s in STATUSES}
    return {"meshbake": __version__, "assets_root": str(root), "out": str(out), **info,
            "started": time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(started)),
            "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "timings_s": {k: round(v, 4) for k, v in timings.items()}, "counts": counts, "assets": entries}


def write(out, report: dict) -> Path:
    return write_text(Path(out) / REPORT_NAME, json.dumps(report, indent=2) + "\n")


def _table(rows, header) -> str:
    widths = [max(len(str(r[i])) for r in [header] + rows) for i in range(len(header))]
    lines = ["  ".join(str(c).ljust(w) for c, w in zip(r, widths)).rstrip() for r in [header] + rows]
    return "\n".join(lines)


def summary_table(report: dict) -> str:
    rows = []
    for e in report["assets"]:
        if e["status"] == "skipped":
            continue
        secs = f"{e['wall_s']:.2f}" if "wall_s" in e else "-"
        hit = f"{100 * e['hit_fraction']:.1f}%" if "hit_fraction" in e else "-"
        rays = f"{e['rays']:,}" if "rays" in e else "-"
        rows.append([e["id"], e["status"], secs, rays, hit, e["reason"] or ""])
    c = report["counts"]
    lines = [_table(rows, ["asset", "status", "time_s", "rays", "hit", "reason"])] if rows else []
    if c["skipped"]:
        lines.append(f"{c['skipped']} unchanged asset{'s' * (c['skipped'] != 1)} skipped")
    lines.append(f"{c['total']} assets: {c['baked']} baked, {c['failed']} failed, {c['skipped']} skipped, "
                 f"{c['unpaired']} unpaired in {report['timings_s']['total']:.2f} s "
                 f"({report['executor']}, workers: {report['workers']})")
    return "\n".join(lines)


def plan_table(plan) -> str:
    rows = [[j.action, j.id, j.reason] for j in plan]
    rows += [["fail" if p["status"] == "failed" else p["status"], p["id"], p["reason"]] for p in plan.problems]
    rows.sort(key=lambda r: r[1])
    n_bake = sum(j.action == "bake" for j in plan)
    tail = (f"{n_bake} to bake, {len(plan) - n_bake} unchanged, "
            f"{sum(p['status'] == 'unpaired' for p in plan.problems)} unpaired, "
            f"{sum(p['status'] == 'failed' for p in plan.problems)} invalid")
    return (_table(rows, ["action", "asset", "reason"]) + "\n" if rows else "") + tail
