"""The sweep's table: one row per finished run, in grid order, written as
``results.parquet`` (pyarrow) and ``results.csv`` (floats in full precision).

A row holds the run's key, its grid values, its verdict (``status``, and ``verdict``: its one
line with the reasons), whether its metrics cover less than the whole road
(``metrics_partial``), every metric of its ``summary.json``, the change of each metric vs the
passive run that differs from it only in the controller (``<metric>_vs_passive_pct``, when
``passive`` is in the grid), the worker, the run's own time and the ``hil-run`` command that
makes the same run.
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path

from hil.record.metrics import percent_changes
from hil.record.verdict import Verdict
from sweep.plan import SweepRun

PASSIVE = "passive"
CHANGE_SUFFIX = "_vs_passive_pct"
TAIL = ("worker", "run_s", "error", "command")


def _scalar(value: object) -> object:
    if value is None or isinstance(value, bool | int | float | str):
        return value
    return json.dumps(value, sort_keys=True, default=str)


def _verdict_line(verdict: object) -> str | None:
    """The run's verdict as its one line (``run stopped at t = 1.200 s: ...``)."""
    if not isinstance(verdict, dict):
        return None
    try:
        return Verdict(**verdict).line()
    except TypeError:  # a verdict of another shape: as text
        return json.dumps(verdict, sort_keys=True)


def row_of(run: SweepRun, summary: dict) -> dict:
    """The row of ``run`` from its stored summary."""
    row: dict = {"run": run.key, **run.axes, "status": summary.get("status"),
                 "verdict": _verdict_line(summary.get("verdict")),
                 "metrics_partial": (summary.get("metrics_span") or {}).get("partial")}
    metrics = summary.get("metrics") or {}
    row.update({name: _scalar(v) for name, v in metrics.items()})
    sweep = summary.get("sweep", {})
    row.update(worker=sweep.get("worker"), run_s=sweep.get("run_s"),
               error=sweep.get("error") or summary.get("stop_reason"), command=run.command)
    return row


def _finite_values(row: dict, names: list[str]) -> dict:
    return {n: row[n] for n in names if isinstance(row.get(n), int | float)
            and not isinstance(row[n], bool) and math.isfinite(row[n])}


def add_changes(rows: list[dict], runs: list[SweepRun], metrics: list[str]) -> None:
    """Add ``<metric>_vs_passive_pct`` to each row whose passive twin (same axes but the
    controller) finished; nothing when the grid has no controller axis with passive."""
    if not runs or "controller" not in runs[0].axes:
        return
    by_axes = {}
    for run, row in zip(runs, rows, strict=True):
        if run.axes["controller"] == PASSIVE:
            twin = tuple((k, v) for k, v in run.axes.items() if k != "controller")
            by_axes[twin] = row
    if not by_axes:
        return
    for run, row in zip(runs, rows, strict=True):
        twin = by_axes.get(tuple((k, v) for k, v in run.axes.items() if k != "controller"))
        base = _finite_values(twin, metrics) if twin else {}
        change = percent_changes(_finite_values(row, metrics), base) if twin else {}
        for m in metrics:
            row[m + CHANGE_SUFFIX] = change.get(m)


def build_rows(runs: list[SweepRun], summaries: dict[str, dict]) -> list[dict]:
    """The rows of the runs that have a summary, in grid order, with the changes vs passive."""
    done = [run for run in runs if run.key in summaries]
    rows = [row_of(run, summaries[run.key]) for run in done]
    metric_names: list[str] = []
    for run in done:
        for name in (summaries[run.key].get("metrics") or {}):
            if name not in metric_names:
                metric_names.append(name)
    add_changes(rows, done, metric_names)
    return rows


def columns_of(rows: list[dict]) -> list[str]:
    """Every column in first-seen order, with the worker, time, error and command last."""
    cols: list[str] = []
    for row in rows:
        cols.extend(c for c in row if c not in cols and c not in TAIL)
    return cols + list(TAIL)


def _column_array(values: list) -> object:
    import pyarrow as pa  # heavy; loaded only when a table is written

    try:
        return pa.array(values)
    except (pa.ArrowInvalid, pa.ArrowTypeError):  # mixed kinds: text, as the CSV has it
        return pa.array([None if v is None else str(v) for v in values])


def write_parquet(rows: list[dict], path: Path) -> Path:
    """``rows`` as a parquet file (written beside, then moved into place)."""
    import pyarrow as pa  # heavy; loaded only when a table is written
    import pyarrow.parquet as pq

    cols = columns_of(rows)
    table = pa.table({c: _column_array([r.get(c) for r in rows]) for c in cols})
    tmp = path.with_name(path.name + ".tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)
    return path


def write_csv(rows: list[dict], path: Path) -> Path:
    """``rows`` as CSV; floats as ``repr`` (reads back to the same double)."""
    cols = columns_of(rows)
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(cols)
        for row in rows:
            writer.writerow(["" if row.get(c) is None else repr(row[c])
                             if isinstance(row[c], float) else row[c] for c in cols])
    os.replace(tmp, path)
    return path
