"""One word, one meaning: each baseline is named by what it is (the passive damper at its
passive coefficient; the passive law on the MR damper), and the same name gives the same
number in hil-run's printed row, summary.json, the sweep table and the paper report."""

from __future__ import annotations

import csv
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from hil.baselines import BASELINES, PASSIVE_DAMPER
from hil.config import RunConfig
from hil.record.metrics import percent_changes
from hil.run import execute
from paper.experiment import reductions
from sweep.errors import SweepError
from sweep.plan import SweepRun
from sweep.table import build_rows, read_rows, write_csv, write_parquet

REPO = Path(__file__).resolve().parents[2]
METRICS = ("body_acc_rms", "tire_load_rms", "sws_rms")


def _hil_run(tmp_path: Path, *args: str) -> tuple[str, dict]:
    out = tmp_path / "_".join(a.strip("-") for a in args)
    res = subprocess.run([sys.executable, "-m", "hil.cli", "--offline", "--duration", "2",
                          "--no-plots", *args, "--out", str(out)], capture_output=True,
                         text=True, timeout=120, cwd=REPO,
                         env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert res.returncode == 0, res.stderr[-2000:]
    return res.stdout, json.loads((out / "summary.json").read_text())


def _printed_change(stdout: str, label: str) -> float:
    line = next(ln for ln in stdout.splitlines() if ln.startswith(label))
    return float(re.findall(r"([+-]\d+\.\d+) %", line)[0])


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """hil-run with the mixed law and with the passive law (both on the MR damper), each
    with its passive damper baseline."""
    tmp = tmp_path_factory.mktemp("baselines")
    return {ctl: _hil_run(tmp, "--controller", ctl) for ctl in ("mixed", "passive")}


def test_hil_run_names_its_baseline_and_prints_its_change(runs):
    stdout, summary = runs["passive"]
    header = next(ln for ln in stdout.splitlines() if "change" in ln and "damper" in ln)
    assert header.split() == ["passive", "damper", "passive", "law", "change"]
    assert f"passive damper: {BASELINES[PASSIVE_DAMPER]}; c_passive = 1600 N.s/m" in stdout
    base = summary["baseline"]
    assert base["name"] == PASSIVE_DAMPER and base["damper"] == "passive"
    assert base["c_passive"] == 1600.0
    printed = _printed_change(stdout, "RMS body acceleration")
    assert printed == pytest.approx(base["change_percent"]["body_acc_rms"], abs=0.005)
    # the passive law on the MR damper is another damper than the passive one
    assert abs(printed) > 1.0


def test_the_sweep_table_gives_the_same_numbers_under_the_same_names(runs, tmp_path):
    summaries = {ctl: s for ctl, (_, s) in runs.items()}
    grid = [SweepRun(i, f"r{i}", {"controller": ctl}, f"hil-run --controller {ctl}",
                     RunConfig(), {}) for i, ctl in enumerate(("passive", "mixed"))]
    rows = build_rows(grid, {f"r{i}": summaries[ctl] for i, ctl in enumerate(("passive",
                                                                               "mixed"))})
    for row, ctl in zip(rows, ("passive", "mixed"), strict=True):
        stdout, summary = runs[ctl]
        for m in METRICS:  # vs the passive damper: hil-run's own change
            assert row[f"{m}_vs_passive_damper_pct"] == summary["baseline"]["change_percent"][m]
        assert row["body_acc_rms_vs_passive_damper_pct"] == pytest.approx(
            _printed_change(stdout, "RMS body acceleration"), abs=0.005)
    law = summaries["passive"]["metrics"]
    for m in METRICS:  # vs the passive law: the grid's passive twin
        assert rows[0][f"{m}_vs_passive_law_pct"] == 0.0
        assert rows[1][f"{m}_vs_passive_law_pct"] == pytest.approx(
            100 * (summaries["mixed"]["metrics"][m] - law[m]) / abs(law[m]), rel=1e-12)
    meta = pq.read_table(write_parquet(rows, tmp_path / "t.parquet")).schema.metadata
    assert meta[b"hil.sweep.schema"] == b"2"
    assert b"_vs_passive_law_pct: vs the passive law" in meta[b"hil.sweep.changes"]


def test_the_paper_reports_the_same_change_vs_the_passive_damper(runs, tmp_path):
    """The paper's passive row is a run of the passive damper (controller passive on damper
    passive); its reductions give hil-run's printed change for the mixed law."""
    passive = execute(RunConfig(offline=True, duration=2.0, controller="passive",
                                damper="passive", compare=None, plots=False, quiet=True,
                                out=tmp_path / "paper_passive"), say=lambda _: None)
    stdout, mixed = runs["mixed"]
    change = reductions({"bump": {"passive": passive, "mixed": mixed}})["bump"]["mixed"]
    for m in METRICS:
        assert change[m] == pytest.approx(mixed["baseline"]["change_percent"][m], abs=1e-9)
    assert change["body_acc_rms"] == pytest.approx(
        _printed_change(stdout, "RMS body acceleration"), abs=0.005)
    assert percent_changes(mixed["metrics"], passive["metrics"])["sws_rms"] == change["sws_rms"]


def test_an_old_sweep_table_reads_under_the_new_names(tmp_path):
    old = [{"run": "r0", "controller": "mixed", "body_acc_rms": 1.3,
            "body_acc_rms_vs_passive_pct": -20.17, "worker": "w", "run_s": 0.1, "error": None,
            "command": "hil-run"}]
    pq.write_table(pa.Table.from_pylist(old), tmp_path / "old.parquet")  # no schema metadata
    write_csv(old, tmp_path / "old.csv")
    for path in (tmp_path / "old.parquet", tmp_path / "old.csv"):
        row = read_rows(path)[0]
        assert "body_acc_rms_vs_passive_pct" not in row
        assert float(row["body_acc_rms_vs_passive_law_pct"]) == -20.17
    table = pa.Table.from_pylist(old).replace_schema_metadata({"hil.sweep.schema": "9"})
    pq.write_table(table, tmp_path / "future.parquet")
    with pytest.raises(SweepError, match="a sweep table of schema 9; this bench reads "
                                         "schemas 1 and 2"):
        read_rows(tmp_path / "future.parquet")
    with (tmp_path / "old.csv").open() as fh:
        assert "body_acc_rms_vs_passive_pct" in next(csv.reader(fh))
