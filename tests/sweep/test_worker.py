"""A sweep run on a worker, in this process: the FMU shipped by content, a run that raises
(the FMU refuses a start value) becomes a failed row and runs again on resume, the run's
files come back."""

from __future__ import annotations

import hashlib
from dataclasses import replace

from sweep_helpers import write

import plant_fmu
from hil.cli.sweep import CommandLineRuns
from hil.record.channels import load_channels
from sweep.plan import plan_sweep
from sweep.spec import read_sweep
from sweep.store import RunStore
from sweep.table import build_rows
from sweep.worker import RunTask, run_task

SWEEP = """
[grid]
controller = ["passive", "mixed"]
[fixed]
duration = 0.5
[set]
c_max = [3000.0, 3500.0]
"""


def _plan(tmp_path):
    path = write(tmp_path, "s.toml", SWEEP)
    runs = CommandLineRuns()
    return plan_sweep(read_sweep(path, runs.options), runs)


def test_the_plant_fmu_ships_by_content(tmp_path):
    plan = _plan(tmp_path)
    fmu = plant_fmu.fmu_path("quarter_car", 2)
    digest = hashlib.sha256(fmu.read_bytes()).hexdigest()
    assert set(plan.assets) == {digest}
    assert plan.assets[digest].data == fmu.read_bytes()
    assert {r.files["fmu"] for r in plan.runs} == {digest}
    assert len({r.key for r in plan.runs}) == 4


def test_a_run_that_raises_is_a_failed_row_and_runs_again(tmp_path):
    plan = _plan(tmp_path)
    store = RunStore(tmp_path / "out")
    # the last run as a worker would get it from a client that did not check it: a start
    # value the FMU refuses
    bad = plan.runs[-1]
    outcomes = {}
    for run in plan.runs:
        config = replace(run.config, set_values={"ms": -1.0}) if run is bad else run.config
        outcome = run_task(RunTask(run.key, config, run.files, keep_files=True), plan.assets)
        outcomes[run.key] = outcome
        store.save(run, outcome)
    assert outcomes[bad.key]["summary"]["status"] == "failed"
    assert "ms = -1 rejected" in outcomes[bad.key]["error"]  # what the FMU itself logged
    good = [r for r in plan.runs if r is not bad]
    assert {outcomes[r.key]["summary"]["status"] for r in good} == {"completed"}
    assert set(store.done()) == {r.key for r in good}  # the failed one runs again on resume
    rows = {r["run"]: r for r in build_rows(plan.runs, store.stored())}
    assert len(rows) == 4
    assert rows[bad.key]["status"] == "failed" and "ms = -1 rejected" in rows[bad.key]["error"]
    assert rows[bad.key]["verdict"].startswith("run failed in phase check")
    assert rows[bad.key].get("body_acc_rms") is None
    for run in good:
        assert rows[run.key]["verdict"] == "run completed"
        assert rows[run.key]["metrics_partial"] is False
        channels = load_channels(store.runs / run.key)  # back from the worker's own folder
        assert channels["t"].size == 500
        summary = store.stored()[run.key]
        assert summary["config"]["plant"]["fmu"] is None  # the client's own option, not the copy
        assert summary["fmu"] == str(plant_fmu.fmu_path("quarter_car", 2))
        assert summary["sweep"]["command"] == run.command
