"""The sweep's folder: one ``runs/<key>/summary.json`` per finished run, written by the
client as each result comes in (atomically), so an interrupted sweep keeps every run that
finished and a rerun with the same folder skips them."""

from __future__ import annotations

import json
import time
from pathlib import Path

from hil.config import section_of
from hil.errors import ConfigError
from hil.record.summary import SUMMARY_NAME, write_summary
from hil.run import prepare_folder
from sweep.assets import files_of
from sweep.errors import SweepError
from sweep.plan import SweepRun

RUNS = "runs"
#: A stored run with this status is run again on resume.
RETRIED = ("failed",)


def _client_paths(summary: dict, run: SweepRun) -> None:
    """The run's files as the client names them (the worker ran local copies)."""
    config = summary.get("config")
    if isinstance(config, dict):
        for field in ("fmu", "mapping", "coefficients"):
            value = getattr(run.config, field)
            config[section_of(field)][field] = None if value is None else str(value)
        road = config[section_of("road_options")].get("road_options")
        if isinstance(road, dict) and "csv_path" in road:
            road["csv_path"] = str(run.config.road_options.get("csv_path"))
    if "fmu" in summary:
        summary["fmu"] = str(files_of(run.config)["fmu"])


class RunStore:
    """``DIR/runs/<key>/``: each run's summary (always) and files (``--keep-runs``)."""

    def __init__(self, out: Path):
        try:
            self.out = prepare_folder(Path(out), "sweep", "sweep")
        except ConfigError as exc:
            raise SweepError(str(exc)) from exc
        self.runs = self.out / RUNS
        self.runs.mkdir(exist_ok=True)
        self.saved = 0
        self.save_s = 0.0  # the client's time storing results [s]

    def stored(self) -> dict[str, dict]:
        """Every readable stored summary, by key."""
        out = {}
        for path in sorted(self.runs.glob(f"*/{SUMMARY_NAME}")):
            try:
                summary = json.loads(path.read_text())
            except (OSError, ValueError):
                continue  # half a file from a crash: the run goes again
            key = path.parent.name
            if isinstance(summary, dict) and summary.get("sweep", {}).get("key") == key:
                out[key] = summary
        return out

    def done(self) -> dict[str, dict]:
        """The stored summaries of runs that need not run again, by key."""
        return {k: s for k, s in self.stored().items() if s.get("status") not in RETRIED}

    def save(self, run: SweepRun, outcome: dict) -> dict:
        """Store ``outcome`` of ``run`` (its files, then its summary last); the summary."""
        t0 = time.perf_counter()
        folder = self.runs / run.key
        folder.mkdir(exist_ok=True)
        for name, data in outcome.get("files", {}).items():
            target = folder / name
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
        summary = dict(outcome["summary"])
        _client_paths(summary, run)
        summary["sweep"] = {"key": run.key, "index": run.index, "axes": run.axes,
                            "command": run.command, "worker": outcome.get("worker"),
                            "pid": outcome.get("pid"), "run_s": outcome.get("run_s"),
                            "plants": outcome.get("plants"), "task_s": outcome.get("task_s"),
                            "error": outcome.get("error")}
        write_summary(folder, summary)
        self.saved += 1
        self.save_s += time.perf_counter() - t0
        return summary
