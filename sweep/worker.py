"""One sweep run on a worker: ``hil.run.execute`` in a scratch folder, plants reused.

Each worker process keeps one :class:`~hil.plant.reuse.PlantPool` (a run's FMU instance is
reset and handed to the next run, not freed) and one scratch folder: the shipped files (by
digest) and the runs' folders, removed when the process ends. The outcome goes back to the
client, which alone writes the sweep's folder, so workers need no shared disk.
"""

from __future__ import annotations

import atexit
import json
import os
import shutil
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

from hil.config import RunConfig
from hil.plant.reuse import PlantPool, reusing_plants
from hil.record.summary import SUMMARY_NAME
from hil.record.verdict import failed
from hil.run import execute
from sweep.assets import Asset, with_files, write_assets

#: This process's plants, kept between runs.
POOL = PlantPool()
_SCRATCH: list[Path] = []
_WRITTEN: dict[str, Path] = {}


@dataclass(frozen=True)
class RunTask:
    """What a worker needs for one run: its key, config, files (field -> digest), and
    whether to send back the run's files."""

    key: str
    config: RunConfig
    files: dict
    keep_files: bool = False


def _scratch() -> Path:
    if not _SCRATCH:
        _SCRATCH.append(Path(tempfile.mkdtemp(prefix="hil-sweep-")))
        atexit.register(_clean_up)
    return _SCRATCH[0]


def _clean_up() -> None:
    POOL.close()
    for folder in _SCRATCH:
        shutil.rmtree(folder, ignore_errors=True)


def worker_name() -> str:
    """The Dask worker's name, or ``pid N`` outside a Dask worker."""
    try:
        from distributed import get_worker  # heavy; only where a worker already has it

        return str(get_worker().name)
    except (ImportError, ValueError):
        return f"pid {os.getpid()}"


def pass_through(assets: dict[str, Asset]) -> dict[str, Asset]:
    """The shipped files as a task of their own (the scheduler can recompute it when the
    worker holding them dies)."""
    return assets


def _files_of(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and p.relative_to(folder) != Path(SUMMARY_NAME)}


def _failed_summary(folder: Path, error: str) -> dict:
    """The summary the run wrote with its failed verdict; before it had a folder (the checks
    before a run), a failed verdict of phase check."""
    try:
        summary = json.loads((folder / SUMMARY_NAME).read_text())
    except (OSError, ValueError):
        summary = {"verdict": failed("check", error).to_json()}
    return {**summary, "status": "failed", "error": error}


def run_task(task: RunTask, assets: dict[str, Asset]) -> dict:
    """Run ``task`` here; its outcome: summary, error (None when the run raised nothing),
    the run's own time [s], the worker, plants opened or reused, files if asked, and the
    task's start and end (Unix time [s])."""
    started = time.time()
    scratch = _scratch()
    paths = write_assets(assets, task.files, scratch / "files", _WRITTEN)
    folder = Path(tempfile.mkdtemp(prefix=f"run-{task.key}-", dir=scratch)) / "run"
    config = replace(with_files(task.config, paths), out=folder, plots=False, quiet=True)
    before = POOL.counts()
    t0 = time.perf_counter()
    error = None
    try:
        with reusing_plants(POOL):
            summary = execute(config, say=lambda _line: None)
    except Exception as exc:  # a run that raises is a failed row, not the end of the sweep
        error = f"{type(exc).__name__}: {exc}"
        summary = _failed_summary(folder, error)
    run_s = time.perf_counter() - t0
    after = POOL.counts()
    files = _files_of(folder) if task.keep_files and folder.is_dir() else {}
    shutil.rmtree(folder.parent, ignore_errors=True)
    return {"key": task.key, "summary": summary, "error": error, "run_s": run_s,
            "worker": worker_name(), "pid": os.getpid(), "files": files,
            "plants": {k: after[k] - before[k] for k in after},
            "task_s": [started, time.time()]}
