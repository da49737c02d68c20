"""A sweep from start to end: skip what is done, run the rest on Dask, store each result as
it comes, write the table and ``sweep.json``.

Each run is one Dask task keyed by the run's key; the shipped files are one task of their
own that every run depends on, so a worker fetches them once and the scheduler can
recompute them if the worker holding them dies. A worker that dies takes no result with it:
the scheduler gives its tasks to the others, and a result is stored when its future
resolves, once. Ctrl-C at any moment (the cluster starting, the runs, the cluster stopping)
cancels what is left, then writes the table of what finished, Ctrl-C held meanwhile.
"""

from __future__ import annotations

import asyncio
import datetime as _dt
import hashlib
import json
import sys
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from hil.loop.interrupts import deferred_interrupts
from hil.record.summary import json_default
from hil.record.verdict import failed
from sweep.cluster import open_client
from sweep.plan import SweepPlan, SweepRun
from sweep.progress import Progress
from sweep.store import RunStore
from sweep.table import build_rows, write_csv, write_parquet
from sweep.worker import RunTask, pass_through, run_task

SWEEP_SUMMARY = "sweep.json"


@dataclass
class SweepResult:
    """What a sweep did: its status (completed or interrupted), counts, time, rows, files."""

    status: str
    total: int
    already_done: int
    ran: int
    failed: int
    wall_s: float
    rows: list[dict]
    out: Path
    store_ms_per_result: float | None = None
    files: dict[str, Path] = field(default_factory=dict)
    #: A Ctrl-C (or SIGTERM) came while the table was written: held until it was whole, then
    #: the sweep ends as interrupted although every run in it had finished.
    stopped_in_write_up: bool = False

    @property
    def runs_per_s(self) -> float | None:
        """Runs finished per second of wall time in this session."""
        return self.ran / self.wall_s if self.ran and self.wall_s > 0 else None


def _failed_outcome(run: SweepRun, exc: BaseException) -> dict:
    """The outcome of a task that gave no result (its workers died, it was cancelled)."""
    error = f"{type(exc).__name__}: {exc}"
    summary = {"status": "failed", "error": error, "verdict": failed("run", error).to_json()}
    return {"key": run.key, "summary": summary, "error": error, "run_s": None, "worker": None,
            "pid": None, "files": {}, "plants": None}


def _submit(client: object, plan: SweepPlan, todo: list[SweepRun], keep: bool) -> dict:
    digest = hashlib.sha256("".join(sorted(plan.assets)).encode()).hexdigest()[:16]
    assets = client.submit(pass_through, plan.assets, key=f"hil-sweep-files-{digest}",
                           pure=False)
    suffix = "-keep" if keep else ""
    return {client.submit(run_task, RunTask(run.key, run.config, run.files, keep), assets,
                          key=f"hil-run-{run.key}{suffix}", pure=False): run for run in todo}


def _collect(client: object, futures: dict, store: RunStore, progress: Progress) -> bool:
    """Store each result as it comes; False when Ctrl-C stopped it (the rest cancelled)."""
    from distributed import as_completed  # heavy; loaded only when a sweep runs

    pending = set(futures)
    try:
        for future in as_completed(list(futures)):
            run = futures[future]
            try:
                outcome = future.result()
            except (Exception, asyncio.CancelledError) as exc:  # a lost run is a failed row
                outcome = _failed_outcome(run, exc)
            summary = store.save(run, outcome)
            pending.discard(future)
            progress.update(failed=summary.get("status") == "failed")
    except KeyboardInterrupt:
        client.cancel(list(pending))
        return False
    return True


def run_sweep(plan: SweepPlan, out: Path, *, workers: int | None = None,
              scheduler: str | None = None, keep_runs: bool = False,
              say: Callable[[str], None] = print, stream: TextIO = sys.stderr) -> SweepResult:
    """Run on Dask what ``plan`` has not done yet in ``out``, write the table and
    ``sweep.json``; the result (status "interrupted" after Ctrl-C)."""
    store = RunStore(out)
    started = _dt.datetime.now().isoformat(timespec="seconds")
    keys = {run.key for run in plan.runs}
    done = {k: v for k, v in store.done().items() if k in keys}
    todo = [run for run in plan.runs if run.key not in done]
    progress = Progress(len(plan.runs), len(done), stream)
    completed, t0 = True, time.perf_counter()
    try:
        say(f"sweep: {len(plan.runs)} runs, {len(done)} already done in {store.out}, "
            f"{len(todo)} to run")
        if todo:
            with open_client(workers, scheduler, say) as client:
                progress.t0, t0 = progress.clock(), time.perf_counter()
                completed = _collect(client, _submit(client, plan, todo, keep_runs), store,
                                     progress)
    except KeyboardInterrupt:  # while the cluster started or stopped: what finished stays
        completed = False
    wall = time.perf_counter() - t0 if todo else 0.0
    with deferred_interrupts(reraise=False) as held:  # the table of what finished, whole
        progress.finish()
        rows = build_rows(plan.runs, store.stored())
        result = SweepResult("completed" if completed else "interrupted", len(plan.runs),
                             len(done), progress.ran,
                             sum(r["status"] == "failed" for r in rows), wall, rows, store.out,
                             1e3 * store.save_s / store.saved if store.saved else None)
        result.files = _write_outputs(result, plan, started, scheduler)
    result.stopped_in_write_up = held.first is not None
    return result


def _write_json(path: Path, obj: dict) -> Path:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2, default=json_default))
    tmp.replace(path)
    return path


def _write_outputs(result: SweepResult, plan: SweepPlan, started: str,
                   scheduler: str | None) -> dict[str, Path]:
    """The table (parquet, CSV) and ``sweep.json``: what the sweep did, counted."""
    out = result.out
    files = {"parquet": write_parquet(result.rows, out / "results.parquet"),
             "csv": write_csv(result.rows, out / "results.csv")}
    by_worker = Counter(r["worker"] for r in result.rows if r.get("worker"))
    summary = {
        "status": result.status, "file": str(plan.spec.path), "started": started,
        "finished": _dt.datetime.now().isoformat(timespec="seconds"),
        "cluster": scheduler or "local", "total": result.total,
        "already_done": result.already_done, "ran": result.ran, "failed": result.failed,
        "in_table": len(result.rows), "wall_s": round(result.wall_s, 3),
        "runs_per_s": result.runs_per_s, "runs_by_worker": dict(by_worker),
        "run_s_sum": sum(r["run_s"] or 0.0 for r in result.rows),
        "store_ms_per_result": result.store_ms_per_result,
    }
    files["summary"] = _write_json(out / SWEEP_SUMMARY, summary)
    return files
