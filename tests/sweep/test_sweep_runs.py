"""Sweeps run for real: on the local Dask cluster, on a Dask cluster of separate processes on
loopback with one worker killed mid-sweep, interrupted by Ctrl-C and resumed; each row is the
single ``hil-run --offline`` run of the same options, to the last digit."""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

import pytest
from sweep_helpers import cli, run_cli, stored, table, write

import sweep.runner
from hil.cli import main as hil_run
from hil.record.channels import load_channels

pytestmark = pytest.mark.slow
PER_RUN = ("worker", "run_s")  # where and how long: the only columns that may differ


def _same_table(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in PER_RUN} for r in rows]


def test_the_local_sweep_makes_every_run_once_with_its_change_vs_passive(local_sweep):
    rows = table(local_sweep)
    assert len(rows) == len({r["run"] for r in rows}) == 16
    assert {r["status"] for r in rows} == {"completed"}
    order = [(r["controller"], r["road"], r["speed"], r["seed"]) for r in rows]
    assert order[:3] == [("passive", "bump", 10.0, 0), ("passive", "bump", 10.0, 1),
                         ("passive", "bump", 20.0, 0)]
    passive = {(r["road"], r["speed"], r["seed"]): r for r in rows if r["controller"] == "passive"}
    for r in rows:
        p = passive[(r["road"], r["speed"], r["seed"])]
        for m in ("body_acc_rms", "tire_load_rms", "sws_rms"):
            assert r[f"{m}_vs_passive_law_pct"] == 100.0 * (r[m] - p[m]) / abs(p[m])
    summary = json.loads((local_sweep / "sweep.json").read_text())
    assert (summary["status"], summary["total"], summary["ran"], summary["failed"],
            summary["in_table"]) == ("completed", 16, 16, 0, 16)
    assert sum(summary["runs_by_worker"].values()) == 16
    for name in ("comfort_vs_road_holding.png", "change_heatmap.png"):
        assert (local_sweep / name).stat().st_size > 10_000


def test_each_worker_process_reuses_one_plant_for_all_its_runs(local_sweep):
    by_worker: dict[str, list[dict]] = defaultdict(list)
    for summary in stored(local_sweep).values():
        by_worker[summary["sweep"]["worker"]].append(summary["sweep"])
    assert len(by_worker) == 2  # both workers took part
    for runs in by_worker.values():
        assert len({r["pid"] for r in runs}) == 1  # one process for all of a worker's runs
        # two instances per worker: the run's plant and the probe before each run
        assert sum(r["plants"]["opened"] for r in runs) == 2
        assert sum(r["plants"]["reused"] for r in runs) == 2 * (len(runs) - 1)


@pytest.mark.parametrize(("controller", "road", "speed", "seed"),
                         [("mixed", "iso8608", 20.0, 1), ("passive", "bump", 10.0, 0)])
def test_a_sweep_row_is_the_single_offline_run_to_the_last_digit(local_sweep, tmp_path,
                                                                 controller, road, speed, seed):
    row = next(r for r in table(local_sweep) if (r["controller"], r["road"], r["speed"],
                                                 r["seed"]) == (controller, road, speed, seed))
    single = tmp_path / "single"
    done = subprocess.run(
        [sys.executable, "-m", "hil.cli", "--offline", "--controller", controller, "--road",
         road, "--speed", f"{speed:g}", "--seed", str(seed), "--duration", "2",
         "--sensors", "estimated", "--set", "c_max=3200", "--out", str(single),
         "--no-plots", "--quiet"], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    metrics = json.loads((single / "summary.json").read_text())["metrics"]
    assert metrics and all(row[m] == v for m, v in metrics.items()), (row, metrics)
    with (local_sweep / "results.csv").open() as fh:
        csv_row = next(r for r in csv.DictReader(fh) if r["run"] == row["run"])
    assert all(float(csv_row[m]) == v for m, v in metrics.items())


# -- a Dask cluster of its own processes on loopback ------------------------------------------

def _start(args: list[str], folder: Path) -> subprocess.Popen:
    folder.mkdir(parents=True, exist_ok=True)
    with (folder / "log.txt").open("w") as log:  # the process keeps its own copy
        return subprocess.Popen([sys.executable, "-m", "dask", *args], cwd=folder, stdout=log,
                                stderr=subprocess.STDOUT,
                                env=dict(os.environ, TMPDIR=str(folder)))


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=15)


@pytest.fixture
def dask_cluster(tmp_path):
    """A ``dask scheduler`` and two ``dask worker`` processes (A, B) on 127.0.0.1: the
    address, the worker processes by name, a client of the test's own."""
    from distributed import Client

    info = tmp_path / "scheduler.json"
    procs = [_start(["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                     "--scheduler-file", str(info)], tmp_path / "scheduler")]
    try:
        deadline = time.monotonic() + 60
        while not info.exists() and time.monotonic() < deadline and procs[0].poll() is None:
            time.sleep(0.1)
        address = json.loads(info.read_text())["address"]
        workers = {name: _start(["worker", address, "--name", name, "--nthreads", "1",
                                 "--no-nanny", "--no-dashboard", "--host", "127.0.0.1"],
                                tmp_path / name) for name in ("A", "B")}
        procs += workers.values()
        client = Client(address, timeout="30s")
        client.wait_for_workers(2, timeout=90)
        yield address, workers, client
        client.close()
    finally:
        for proc in reversed(procs):
            _stop(proc)


def _address_of(client, name: str) -> str:
    workers = client.scheduler_info(n_workers=-1)["workers"]
    return next(addr for addr, w in workers.items() if w["name"] == name)


def _kill_with_runs_in_hand(sweep, out: Path, client, worker, address: str) -> set[str]:
    """Once the sweep has stored a result and worker A holds runs, SIGKILL A; the runs it
    held."""
    deadline = time.monotonic() + 120
    while sweep.poll() is None and time.monotonic() < deadline:
        if (out / "runs").is_dir() and stored(out):
            held = {k.removeprefix("hil-run-").removesuffix("-keep")
                    for k in client.processing([address])[address]
                    if k.startswith("hil-run-")}
            if held:
                worker.send_signal(signal.SIGKILL)
                worker.wait(timeout=15)
                return held
        time.sleep(0.005)
    return set()


def test_a_sweep_on_a_dask_cluster_loses_no_run_when_a_worker_dies(dask_cluster, tmp_path,
                                                                   small_sweep_file,
                                                                   local_sweep):
    address, workers, client = dask_cluster
    out = tmp_path / "out"
    sweep = cli(["sweep", str(small_sweep_file), "--out", str(out), "--scheduler", address,
                 "--keep-runs"], tmp_path)
    held = _kill_with_runs_in_hand(sweep, out, client, workers["A"], _address_of(client, "A"))
    stdout, stderr = sweep.communicate(timeout=180)
    assert held, f"worker A was never caught holding a run:\n{stdout}\n{stderr}"
    assert sweep.returncode == 0, stderr
    rows = table(out)
    assert _same_table(rows) == _same_table(table(local_sweep))  # the local default's table
    by_key = {r["run"]: r for r in rows}
    assert len(by_key) == len(rows) == 16
    assert all(by_key[k]["worker"] == "B" for k in held)  # A's runs moved to B
    summary = json.loads((out / "sweep.json").read_text())
    assert (summary["ran"], summary["failed"], summary["in_table"]) == (16, 0, 16)
    assert summary["runs_by_worker"].get("A", 0) + summary["runs_by_worker"]["B"] == 16
    assert f"Dask: 2 worker(s) on the scheduler at {address}" in stdout
    for key in by_key:  # --keep-runs: the channels came back from the workers' own folders
        assert load_channels(out / "runs" / key)["t"].size == 2000  # 2 s at 1 kHz
        assert not (local_sweep / "runs" / key / "channels.mf4").exists()


# -- Ctrl-C and resume -------------------------------------------------------------------------

RESUME_SWEEP = """
[grid]
controller = ["passive", "mixed", "sh-add", "skyhook"]
road = ["bump", "iso8608"]
seed = [0, 1, 2, 3]
[fixed]
duration = 2.5
"""


def _wait_for_runs(out: Path, n: int, proc, timeout: float = 120) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        if (out / "runs").is_dir() and len(stored(out)) >= n:
            return
        time.sleep(0.005)
    pytest.fail(f"the sweep did not store {n} runs while running")


def test_ctrl_c_keeps_what_finished_and_the_same_command_resumes(tmp_path):
    path = write(tmp_path, "resume.toml", RESUME_SWEEP)
    out = tmp_path / "out"
    args = ["sweep", str(path), "--out", str(out), "--workers", "2", "--no-figures"]
    first = cli(args, tmp_path)
    _wait_for_runs(out, 2, first)
    os.killpg(first.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole process group
    stdout, stderr = first.communicate(timeout=120)
    assert first.returncode == 130, stderr
    assert "Traceback" not in stderr, stderr
    before = stored(out)
    stamps = {k: (out / "runs" / k / "summary.json").stat().st_mtime_ns for k in before}
    assert 2 <= len(before) < 32
    assert {r["run"] for r in table(out)} == set(before)  # the table of what finished
    assert json.loads((out / "sweep.json").read_text())["status"] == "interrupted"

    second = run_cli(args, tmp_path)
    assert second.returncode == 0, second.stderr
    assert (f"sweep: 32 runs, {len(before)} already done in {out}, {32 - len(before)} to run"
            in second.stdout)
    after = stored(out)
    assert len(after) == 32
    for key, summary in before.items():  # not run again
        assert after[key] == summary
        assert (out / "runs" / key / "summary.json").stat().st_mtime_ns == stamps[key]
    summary = json.loads((out / "sweep.json").read_text())
    assert (summary["status"], summary["already_done"], summary["ran"], summary["in_table"]) == (
        "completed", len(before), 32 - len(before), 32)
    rows = table(out)
    assert len({r["run"] for r in rows}) == 32


def test_ctrl_c_while_the_table_is_written_keeps_it_whole_and_exits_130(
        local_sweep, small_sweep_file, tmp_path, monkeypatch, capsys):
    """A Ctrl-C that comes while the table is written is held until the table is whole, then
    acted on: exit 130 and the resume line, not exit 0 as if nobody had pressed it."""
    out = tmp_path / "out"
    shutil.copytree(local_sweep, out)  # every run done: the sweep goes straight to its table
    real_write = sweep.runner.write_parquet

    def write_after_a_ctrl_c(rows, path):
        os.kill(os.getpid(), signal.SIGINT)  # a real signal, to the held handler
        return real_write(rows, path)

    monkeypatch.setattr(sweep.runner, "write_parquet", write_after_a_ctrl_c)
    code = hil_run(["sweep", str(small_sweep_file), "--out", str(out), "--no-figures"])
    err = capsys.readouterr().err
    assert code == 130, err
    assert "sweep interrupted after its runs (the table is whole" in err and "resume with" in err
    assert len(table(out)) == len(table(local_sweep)) == 16
