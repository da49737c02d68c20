"""The table's pieces against independent truth: the Pareto front against a brute-force
dominance check, the change vs passive against its definition, the files against the rows."""

from __future__ import annotations

import csv
import math

import pyarrow.parquet as pq
from hypothesis import given
from hypothesis import strategies as st

from hil.config import RunConfig
from sweep.figures import pareto_front
from sweep.plan import SweepRun
from sweep.table import add_changes, write_csv, write_parquet

coordinate = st.floats(-1e3, 1e3, allow_nan=False).map(lambda v: round(v, 1))


@given(st.lists(st.tuples(coordinate, coordinate), max_size=40))
def test_the_pareto_front_is_exactly_the_points_nothing_dominates(points):
    def dominated(p):
        return any(q[0] <= p[0] and q[1] <= p[1] and q != p for q in points)

    front = pareto_front(points)
    on_front = {points[i] for i in front}
    assert on_front == {p for p in points if not dominated(p)}
    assert len(front) == len(on_front)  # a repeated point is on it once
    xs = [points[i][0] for i in front]
    assert xs == sorted(xs)


def _run(i: int, **axes) -> SweepRun:
    return SweepRun(i, f"k{i}", axes, "hil-run", RunConfig(), {})


def test_the_change_is_against_the_passive_run_that_differs_only_in_the_controller():
    runs = [_run(0, controller="passive", road="bump", seed=0),
            _run(1, controller="mixed", road="bump", seed=0),
            _run(2, controller="passive", road="bump", seed=1),
            _run(3, controller="mixed", road="bump", seed=1),
            _run(4, controller="mixed", road="iso8608", seed=0)]  # no passive twin
    values = [2.0, 1.5, 4.0, 5.0, 3.0]
    rows = [{"body_acc_rms": v, "sws_rms": math.nan if i == 3 else 0.01} for i, v in
            enumerate(values)]
    add_changes(rows, runs, ["body_acc_rms", "sws_rms"])
    assert [r["body_acc_rms_vs_passive_law_pct"] for r in rows] == [0.0, -25.0, 0.0, 25.0, None]
    assert rows[3]["sws_rms_vs_passive_law_pct"] is None  # a NaN metric has no change
    assert rows[1]["sws_rms_vs_passive_law_pct"] == 0.0


def test_the_files_hold_the_rows_to_the_last_digit(tmp_path):
    rows = [{"run": "a", "speed": 10.0, "status": "completed", "x": 0.1 + 0.2, "n": 3,
             "worker": "0", "run_s": 0.5, "error": None, "command": "hil-run --offline"},
            {"run": "b", "speed": 20.0, "status": "failed", "x": None, "n": 4,
             "worker": None, "run_s": None, "error": "FmuError: boom", "command": "hil-run"}]
    pq_rows = pq.read_table(write_parquet(rows, tmp_path / "t.parquet")).to_pylist()
    assert pq_rows == rows
    with write_csv(rows, tmp_path / "t.csv").open() as fh:
        back = list(csv.DictReader(fh))
    assert float(back[0]["x"]) == 0.1 + 0.2 and back[1]["x"] == ""
    assert list(back[0]) == ["run", "speed", "status", "x", "n", "worker", "run_s", "error",
                             "command"]
