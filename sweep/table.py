"""The sweep's table: one row per finished run, in grid order, written as
``results.parquet`` (pyarrow) and ``results.csv`` (floats in full precision).

A row holds the run's key, its grid values, its verdict (``status``, and ``verdict``: its one
line with the reasons), whether its metrics cover less than the whole road
(``metrics_partial``), every metric of its ``summary.json``, the change of each metric vs
each baseline, named by what it is (:mod:`hil.baselines`): ``<metric>_vs_passive_law_pct``
against the run that differs from it only in the controller, ``passive`` (the passive law on
the run's damper; when ``passive`` is in the grid) and ``<metric>_vs_passive_damper_pct``
against the run's own passive damper baseline (when the sweep runs with ``compare =
"passive-damper"``: the number ``hil-run`` prints for the same command), the worker, the
run's own time and the ``hil-run`` command that makes the same run.

Tables written before 2026-12-22 called the passive-law change ``<metric>_vs_passive_pct``;
:func:`read_rows` reads them under the new names. The parquet file's metadata names the
schema (``hil.sweep.schema``) and says what each change column is against.
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path

from hil.baselines import BASELINES, PASSIVE_DAMPER, PASSIVE_LAW, change_column
from hil.record.metrics import percent_changes
from hil.record.verdict import Verdict
from sweep.errors import SweepError
from sweep.plan import SweepRun

PASSIVE = "passive"  # the controller of the passive-law twin
CHANGE_SUFFIX = change_column("", PASSIVE_LAW)  # "_vs_passive_law_pct"
DAMPER_SUFFIX = change_column("", PASSIVE_DAMPER)  # "_vs_passive_damper_pct"
#: The schema of the table: 2 names each baseline (1 had ``_vs_passive_pct`` for the law's).
SCHEMA = "2"
OLD_CHANGE_SUFFIX = "_vs_passive_pct"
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
    damper_change = (summary.get("baseline") or {}).get("change_percent") or {}
    row.update({name + DAMPER_SUFFIX: damper_change.get(name) for name in metrics
                if isinstance(damper_change.get(name), int | float)})
    sweep = summary.get("sweep", {})
    row.update(worker=sweep.get("worker"), run_s=sweep.get("run_s"),
               error=sweep.get("error") or summary.get("stop_reason"), command=run.command)
    return row


def _finite_values(row: dict, names: list[str]) -> dict:
    return {n: row[n] for n in names if isinstance(row.get(n), int | float)
            and not isinstance(row[n], bool) and math.isfinite(row[n])}


def add_changes(rows: list[dict], runs: list[SweepRun], metrics: list[str]) -> None:
    """Add ``<metric>_vs_passive_law_pct`` to each row whose passive-law twin (same axes but
    the controller) finished; nothing when the grid has no controller axis with passive."""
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
    """The rows of the runs that have a summary, in grid order, with the changes vs the
    passive law and the passive damper."""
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
    table = table.replace_schema_metadata({
        "hil.sweep.schema": SCHEMA,
        "hil.sweep.changes": f"<metric>{CHANGE_SUFFIX}: vs {BASELINES[PASSIVE_LAW]}, the run "
                             f"with controller passive and the same other axes; "
                             f"<metric>{DAMPER_SUFFIX}: vs {BASELINES[PASSIVE_DAMPER]}"})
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


def read_rows(path: Path) -> list[dict]:
    """The rows of a sweep table (``results.parquet`` or ``results.csv``, as read back:
    the CSV's cells as text), a table of schema 1 with its ``<metric>_vs_passive_pct``
    columns under their name of schema 2, ``<metric>_vs_passive_law_pct``; SweepError (one
    line, naming the schema) for a parquet table of a schema this code does not know."""
    path = Path(path)
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq  # heavy; loaded only when a table is read

        table = pq.read_table(path)
        schema = (table.schema.metadata or {}).get(b"hil.sweep.schema", b"1").decode()
        if schema not in ("1", SCHEMA):
            raise SweepError(f"{path}: a sweep table of schema {schema}; this bench reads "
                             f"schemas 1 and {SCHEMA}")
        rows = table.to_pylist()
    else:
        with path.open(newline="") as fh:
            rows = list(csv.DictReader(fh))
    return [{(k[: -len(OLD_CHANGE_SUFFIX)] + CHANGE_SUFFIX if k.endswith(OLD_CHANGE_SUFFIX)
              else k): v for k, v in row.items()} for row in rows]
