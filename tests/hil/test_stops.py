"""How runs end: Ctrl-C or SIGTERM at any moment (loading, the baseline, the run, the
write-up, a sweep), a run that ended early compared over the span it covers, and a run
killed outright (SIGKILL) recovered. Real ``hil-run`` processes, the signal sent at a moment
a hook makes certain: a module mapped in the process, a line on stdout, the phase
``summary.json`` says, the rows ``channels.f64`` holds."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from asammdf import MDF

from can_protocol import FrameCodec
from can_protocol.trace import read_trace
from hil.cli.run import span_line
from hil.record.channels import load_channels
from hil.record.metrics import baseline_comparison, cut_channels, rms, run_metrics

REPO = Path(__file__).resolve().parents[2]
ENV = dict(os.environ, PYTHONPATH=str(REPO), PYTHONUNBUFFERED="1")
#: An offline run whose baseline and run take seconds each (the Python ticks, 120 s of road).
LONG_OFFLINE = ["--offline", "--road", "iso8608", "--duration", "120", "--offline-loop",
                "python", "--quiet", "--no-plots"]


def start(args: list[str], cwd: Path) -> subprocess.Popen:
    """``hil-run ARGS`` in its own process, lines unbuffered."""
    return subprocess.Popen([sys.executable, "-m", "hil.cli", *map(str, args)], cwd=cwd,
                            env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for(condition, proc: subprocess.Popen, what: str, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if proc.poll() is not None or time.monotonic() > deadline:
            out, err = proc.communicate()
            pytest.fail(f"{what} never came (exit {proc.returncode}):\n{out}\n{err}")
        time.sleep(0.005)


def wait_for_line(proc: subprocess.Popen, text: str) -> list[str]:
    """Read stdout until a line holding ``text``; the lines read."""
    lines = []
    for line in proc.stdout:
        lines.append(line)
        if text in line:
            return lines
    pytest.fail(f"no line '{text}' on stdout: {lines}\n{proc.stderr.read()}")


def phase_of(folder: Path) -> str | None:
    try:
        return json.loads((folder / "summary.json").read_text()).get("phase")
    except (OSError, ValueError):
        return None


def stop(proc: subprocess.Popen, sig: int = signal.SIGINT) -> tuple[str, str]:
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=120)
    return out, err


def summary(folder: Path) -> dict:
    return json.loads((folder / "summary.json").read_text())


def assert_stopped(proc: subprocess.Popen, err: str, folder: Path | None, phase: str) -> dict:
    """Exit 130, no traceback, one line; the folder's verdict stopped by the user."""
    assert proc.returncode == 130, err
    assert "Traceback" not in err, err
    assert len(err.strip().splitlines()) <= 1, err  # none when the report is printed
    if folder is None:
        return {}
    s = summary(folder)
    assert s["status"] == "stopped" and s["verdict"]["stopped_by"] == "user", s["verdict"]
    assert f"phase {phase}" in s["stop_reason"] or phase == "run", s["stop_reason"]
    return s


# -- Ctrl-C at each moment of an offline run -------------------------------------------------


def test_ctrl_c_while_loading_ends_in_one_line_and_makes_no_folder(tmp_path):
    proc = start(["--offline", "--out", tmp_path / "run"], tmp_path)
    maps = Path(f"/proc/{proc.pid}/maps")
    wait_for(lambda: "numpy" in maps.read_text(), proc, "numpy loaded")  # imports under way
    out, err = stop(proc)
    assert_stopped(proc, err, None, "")
    assert "interrupted while starting; nothing was run" in err and out == ""
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("sig, words", [(signal.SIGINT, "Ctrl-C"), (signal.SIGTERM, "SIGTERM")])
def test_a_stop_in_the_baseline_is_a_stopped_verdict_in_phase_baseline(tmp_path, sig, words):
    folder = tmp_path / "run"
    proc = start([*LONG_OFFLINE, "--out", folder], tmp_path)
    wait_for(lambda: (folder / "baseline" / "channels.json").is_file(), proc,
             "the baseline's recorder")
    time.sleep(0.5)  # into its ticks (120 s of road at about 37,000 Python ticks/s)
    out, err = stop(proc, sig)
    s = assert_stopped(proc, err, folder, "baseline")
    assert s["stop_reason"] == f"interrupted ({words}) in phase baseline"
    assert f"interrupted ({words})" in err and str(folder / "summary.json") in err
    assert "metrics" not in s and "phase" not in s
    base = load_channels(folder / "baseline")  # what the baseline recorded is kept
    assert 0 < base["t"].size < 120_000


def test_ctrl_c_in_the_run_keeps_its_rows_and_says_when(tmp_path):
    folder = tmp_path / "run"
    proc = start([*LONG_OFFLINE, "--compare", "none", "--out", folder], tmp_path)
    wait_for(lambda: phase_of(folder) == "run", proc, "phase run")
    time.sleep(0.5)  # into the ticks (120 s of road at about 37,000 Python ticks/s)
    out, err = stop(proc)
    s = assert_stopped(proc, err, folder, "run")
    assert s["stop_reason"] == "interrupted (Ctrl-C)"
    t = load_channels(folder)["t"]
    assert 0 < t.size == s["ticks_recorded"] < 120_000
    assert s["verdict"]["at_s"] == pytest.approx(t[-1])
    assert s["metrics_span"]["to_s"] == pytest.approx(t[-1]) and s["metrics_span"]["partial"]
    assert "partial: the metrics cover" in out and "run stopped" in out


def test_ctrl_c_in_the_write_up_keeps_the_metrics_and_the_run_verdict(tmp_path):
    folder = tmp_path / "run"
    proc = start(["--offline", "--road", "iso8608", "--duration", "30", "--out", folder],
                 tmp_path)
    wait_for(lambda: phase_of(folder) == "write-up", proc, "phase write-up")
    out, err = stop(proc)
    s = assert_stopped(proc, err, folder, "write-up")
    assert "the run had ended, its records and metrics are complete" in s["stop_reason"]
    assert s["ticks_recorded"] == 30_000 and s["metrics_span"]["partial"] is False
    assert s["metrics"]["body_acc_rms"] > 0 and s["baseline"]["change_percent"]
    assert s["psd"]["bands"]  # the write-up's figures are what a Ctrl-C costs, not its numbers
    assert load_channels(folder)["t"].size == 30_000


# -- the same span for every column -----------------------------------------------------------


@pytest.fixture(scope="module")
def bump_run(tmp_path_factory):
    """A whole offline bump run and its baseline (5 s): their channels."""
    folder = tmp_path_factory.mktemp("bump") / "run"
    res = subprocess.run([sys.executable, "-m", "hil.cli", "--offline", "--quiet",
                          "--no-plots", "--out", str(folder)], cwd=REPO, env=ENV,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    return load_channels(folder), load_channels(folder / "baseline"), summary(folder)


def test_a_run_that_ended_early_is_compared_with_the_baseline_over_its_span(bump_run):
    run, base, whole = bump_run
    c_range = (1200.0, 3500.0)
    early = cut_channels(run, 0.48)  # the rows of a run stopped at 0.48 s
    metrics = run_metrics(early, *c_range)
    part = baseline_comparison(early, base, c_range, metrics, 5.0)
    assert part["span"] == {"from_s": pytest.approx(0.001), "to_s": pytest.approx(0.48),
                            "planned_s": 5.0, "partial": True, "cut": True}
    keep = base["t"] <= 0.48 + 1e-9
    assert np.count_nonzero(keep) == 480
    assert part["metrics"]["body_acc_rms"] == pytest.approx(rms(base["body_acc"][keep]),
                                                            rel=1e-12)
    assert part["metrics"]["sws_rms"] == pytest.approx(rms(base["susp_defl"][keep]), rel=1e-12)
    expected = 100 * (rms(run["body_acc"][:480]) / rms(base["body_acc"][:480]) - 1)
    assert part["change_percent"]["body_acc_rms"] == pytest.approx(expected, rel=1e-9)
    assert "run_metrics" not in part  # the run's own metrics already cover that span
    # the full-length baseline differs: printing it beside the partial run was the bug
    assert whole["baseline"]["metrics"]["body_acc_rms"] != pytest.approx(
        part["metrics"]["body_acc_rms"], rel=0.01)
    line = span_line({"baseline": part, "metrics_span": part["span"], "ticks_recorded": 480})
    assert line == ("partial: every column covers t = 0.001 to 0.480 s of the 5 s planned "
                    "(the run ended early: the passive baseline is cut to the same span)")


def test_a_baseline_that_ended_early_cuts_the_run_to_its_span(bump_run):
    run, base, _ = bump_run
    short = cut_channels(base, 2.0)
    part = baseline_comparison(run, short, (1200.0, 3500.0), run_metrics(run, 1200.0, 3500.0),
                               5.0)
    assert part["span"]["to_s"] == pytest.approx(2.0) and part["span"]["cut"]
    assert part["run_metrics"]["body_acc_rms"] == pytest.approx(rms(run["body_acc"][:2000]))
    assert part["metrics"]["body_acc_rms"] == pytest.approx(rms(base["body_acc"][:2000]))
    assert "the passive baseline ended early" in span_line(
        {"baseline": part, "metrics_span": {}, "ticks_recorded": 5000})


def test_a_whole_run_says_no_span_and_compares_as_before(bump_run):
    run, base, whole = bump_run
    assert whole["baseline"]["span"]["cut"] is False
    assert whole["baseline"]["span"]["to_s"] == pytest.approx(5.0)
    assert whole["baseline"]["metrics"]["body_acc_rms"] == pytest.approx(rms(base["body_acc"]))
    assert span_line(whole) is None


# -- a sweep ---------------------------------------------------------------------------------

SWEEP = """
[grid]
controller = ["passive", "mixed"]
seed = [0, 1]
[fixed]
road = "iso8608"
duration = 2.0
"""


def test_ctrl_c_while_a_sweeps_cluster_starts_writes_the_table_and_the_resume_hint(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(SWEEP)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "hil.cli", "sweep", str(path), "--out",
                             str(out), "--workers", "2", "--no-figures"], cwd=tmp_path, env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    wait_for_line(proc, "4 to run")  # printed as the local cluster starts
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the workers get it too
    out_text, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err, err
    assert (out / "sweep.json").is_file(), out_text + err
    assert json.loads((out / "sweep.json").read_text())["status"] == "interrupted"
    assert (out / "results.csv").is_file() and (out / "results.parquet").is_file()
    assert (f"resume with: hil-run sweep {path} --out {out} --workers 2 --no-figures"
            in err.splitlines()[-1])


# -- real time: Ctrl-C at start-up and mid-run, SIGKILL and recover ---------------------------

RT = ["--road", "bump", "--quiet", "--no-plots"]


def _rows(folder: Path) -> int:
    """Rows ``channels.f64`` holds so far."""
    try:
        names = json.loads((folder / "channels.json").read_text())["names"]
        return (folder / "channels.f64").stat().st_size // (8 * len(names))
    except (OSError, ValueError):
        return 0


@pytest.mark.realtime
def test_ctrl_c_at_real_time_start_up_stops_the_ecu_and_says_start_up(tmp_path):
    folder = tmp_path / "run"
    proc = start([*RT, "--compare", "none", "--out", folder], tmp_path)
    wait_for_line(proc, "bus: ")  # the session is open; the ECU process is starting
    out, err = stop(proc)
    s = assert_stopped(proc, err, folder, "start-up")
    assert s["stop_reason"] == "interrupted (Ctrl-C) in phase start-up"
    assert s.get("ticks_recorded") in (None, 0)


@pytest.mark.realtime
def test_ctrl_c_mid_run_compares_every_column_over_the_span_it_covers(tmp_path):
    folder = tmp_path / "run"
    proc = start([*RT, "--out", folder], tmp_path)
    wait_for(lambda: _rows(folder) >= 400, proc, "400 ticks on disk")  # about 0.45 s
    out, err = stop(proc)
    s = assert_stopped(proc, err, folder, "run")
    t_end = s["metrics_span"]["to_s"]
    assert 0.4 <= t_end < 4.0 and s["metrics_span"]["partial"]
    span = s["baseline"]["span"]
    assert span["to_s"] == t_end and span["cut"] is True
    base = load_channels(folder / "baseline")
    assert base["t"][-1] == pytest.approx(5.0)  # the baseline ran whole; it is cut here
    keep = base["t"] <= t_end + 1e-9
    assert s["baseline"]["metrics"]["body_acc_rms"] == pytest.approx(
        rms(base["body_acc"][keep]), rel=1e-12)
    run = load_channels(folder)
    assert s["baseline"]["change_percent"]["body_acc_rms"] == pytest.approx(
        100 * (rms(run["body_acc"]) / rms(base["body_acc"][keep]) - 1), rel=1e-9)
    assert f"partial: every column covers t = 0.001 to {t_end:.3f} s of the 5 s planned" in out


def _killed_run(tmp_path: Path, name: str) -> tuple[Path, int]:
    """A real-time run SIGKILLed after 1,000 ticks are on disk; its folder and its rows."""
    folder = tmp_path / name
    proc = start([*RT, "--duration", "10", "--trace-format", "mf4", "--out", folder], tmp_path)
    wait_for(lambda: _rows(folder) >= 1000, proc, "1,000 ticks on disk")
    proc.kill()
    proc.communicate(timeout=30)
    time.sleep(0.5)  # the ECU and the bus monitor end on their parent's death
    assert summary(folder)["status"] == "running"
    return folder, _rows(folder)


def _hil(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hil.cli", *map(str, args)], cwd=cwd, env=ENV,
                          capture_output=True, text=True, timeout=300)


@pytest.mark.realtime
def test_a_killed_run_is_recovered_into_a_folder_every_tool_reads(tmp_path):
    folder, n = _killed_run(tmp_path, "killed")
    res = _hil(["recover", folder], tmp_path)
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    s = summary(folder)
    assert s["status"] == "stopped" and s["stop_reason"] == "killed"
    assert s["verdict"]["stopped_by"] == "system" and s["verdict"]["phase"] == "run"
    assert s["ticks_recorded"] == n
    assert not (folder / "channels.f64").exists()
    with MDF(folder / "channels.mf4") as mdf:  # asammdf reads what the kill left
        body = mdf.get("body_acc")
        assert body.samples.size == n and body.timestamps[-1] == pytest.approx(n * 1e-3)
        t0 = mdf.header.start_time.timestamp()
    with MDF(folder / "trace.mf4") as mdf:  # the asked trace, from candump.log, same t = 0
        assert mdf.header.start_time.timestamp() == pytest.approx(t0, abs=1e-6)
    codec = FrameCodec()
    beats = [(m.timestamp, codec.decode_payload("BenchStatus", m.data)["sim_time"])
             for m in read_trace(folder / "candump.log")
             if m.arbitration_id == codec.frame_id("BenchStatus") and not m.is_rx]
    late = [ts - (t0 + sim - 1e-3) for ts, sim in beats if sim > 0]
    assert len(late) >= 9 and all(-0.005 < d < 0.05 for d in late), late  # one time axis
    assert s["metrics_span"] == {"from_s": pytest.approx(0.001), "to_s": pytest.approx(n * 1e-3),
                                 "planned_s": 10.0, "partial": True}
    assert s["verdict"]["at_s"] == pytest.approx(n * 1e-3)
    assert s["baseline"]["span"]["to_s"] == pytest.approx(n * 1e-3)  # compared over it too
    assert s["metrics"]["body_acc_rms"] == pytest.approx(rms(load_channels(folder)["body_acc"]))
    again = _hil(["recover", folder], tmp_path)
    assert again.returncode == 0 and "nothing to recover, the run is already stopped" in \
        again.stdout
    replay = _hil(["replay", folder, "--out", tmp_path / "replay"], tmp_path)
    assert replay.returncode in (0, 1), replay.stderr  # 1: commands differ, still a report
    assert "Sensors frames; answered" in replay.stdout and "Traceback" not in replay.stderr


@pytest.mark.realtime
def test_replay_of_a_killed_run_recovers_it_first_and_says_so(tmp_path):
    folder, n = _killed_run(tmp_path, "killed")
    res = _hil(["replay", folder, "--out", tmp_path / "replay"], tmp_path)
    assert res.returncode in (0, 1), res.stderr
    assert "the run was killed; recovering it first" in res.stdout.splitlines()[0]
    assert summary(folder)["stop_reason"] == "killed"
    assert summary(folder)["ticks_recorded"] == n


@pytest.mark.realtime
def test_a_run_still_going_is_left_alone(tmp_path):
    folder = tmp_path / "alive"
    proc = start([*RT, "--duration", "10", "--compare", "none", "--out", folder], tmp_path)
    try:
        wait_for(lambda: _rows(folder) >= 100, proc, "100 ticks on disk")
        res = _hil(["recover", folder], tmp_path)
        assert res.returncode == 1, res.stdout + res.stderr
        assert f"its run is still going (process {proc.pid}" in res.stdout
        assert len(res.stdout.strip().splitlines()) == 1
        assert summary(folder)["status"] == "running" and (folder / "channels.f64").exists()
    finally:
        stop(proc)
    assert summary(folder)["status"] == "stopped"


def test_a_run_of_another_host_is_left_alone_unless_forced(tmp_path):
    folder = tmp_path / "elsewhere"
    res = _hil(["--offline", "--quiet", "--no-plots", "--compare", "none", "--duration", "0.5",
                "--out", folder], tmp_path)
    assert res.returncode == 0, res.stderr
    s = summary(folder)  # as a folder copied from a machine where the run was killed
    s["status"], s["phase"] = "running", "run"
    s["process"]["host"] = "another-host"
    (folder / "summary.json").write_text(json.dumps(s))
    res = _hil(["recover", folder], tmp_path)
    assert res.returncode == 1 and "started on another-host" in res.stdout, res.stdout
    assert summary(folder)["status"] == "running"
    res = _hil(["recover", folder, "--force"], tmp_path)
    assert res.returncode == 0, res.stderr
    s = summary(folder)
    assert s["status"] == "stopped" and s["stop_reason"] == "killed"
    assert s["ticks_recorded"] == 500 and s["metrics_span"]["to_s"] == pytest.approx(0.5)
