"""Faults during real-time runs: a killed ECU, lost and corrupted frames, Ctrl-C."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hil.record.channels import load_channels

REPO = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.realtime

BASE = ["--road", "bump", "--damper", "ideal", "--sensors", "ideal", "--quiet", "--no-plots"]


def _hil(args, timeout=120):
    return subprocess.run([sys.executable, "-m", "hil.cli", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=REPO,
                          env=dict(os.environ, PYTHONPATH=str(REPO)))


def _summary(folder):
    return json.loads((Path(folder) / "summary.json").read_text())


def test_killed_ecu_gives_failsafe_within_the_watchdog_and_a_restart_resumes(tmp_path):
    out = tmp_path / "kill"
    res = _hil([*BASE, "--duration", "3", "--compare", "none", "--kill-ecu-at", "1.0",
                "--restart-ecu-after", "1.0", "--out", str(out)])
    assert res.returncode == 3, res.stderr[-2000:]  # degraded: the ECU was killed
    s = _summary(out)
    assert s["status"] == "degraded" and s["realtime"]["ticks"] == 3000
    assert any("ECU process killed at t = 1" in r for r in s["verdict"]["reasons"])
    faults = s["faults"]
    kill_t = next(e["t"] for e in faults["events"] if e["fault"] == "ECU process killed")
    restart_t = next(e["t"] for e in faults["events"] if e["fault"] == "ECU process restarted")
    fs = faults["bench_detected"]["failsafe_events"]
    entered = [t for t, what in fs if what == "failsafe entered" and t >= kill_t]
    assert entered, fs
    # the watchdog (20 ms) trips on simulated time: within 20 ms plus one tick of the kill
    assert entered[0] - kill_t <= 0.020 + 0.0015
    left = [t for t, what in fs if what == "failsafe left" and t > restart_t]
    assert left, "control never resumed after the restart"
    # from the last entry before the restart on, nothing valid came: failsafe throughout
    last_entry = max(t for t in entered if t < restart_t)
    ch = load_channels(out)
    t, failsafe = ch["t"], ch["failsafe"]
    gap = (t > last_entry + 0.0015) & (t < restart_t)
    assert last_entry - kill_t < 0.5 * (restart_t - kill_t)
    assert np.all(failsafe[gap] == 1.0)
    assert np.all(ch["current"][gap] == pytest.approx(1.0))  # the failsafe current
    assert np.any(failsafe[t > left[0]] == 0.0)


def test_dropped_and_corrupted_frames_are_counted_and_metrics_hold(tmp_path):
    # the metrics are compared, not the real-time quality of a shared machine
    clean = _hil([*BASE, "--compare", "none", "--accept-degraded",
                  "--out", str(tmp_path / "clean")])
    assert clean.returncode == 0, clean.stderr[-2000:]
    bad = _hil([*BASE, "--compare", "none", "--drop", "0.05", "--corrupt", "0.01",
                "--out", str(tmp_path / "bad")])
    assert bad.returncode == 3, bad.stderr[-2000:]  # degraded: frames lost and corrupted
    s = _summary(tmp_path / "bad")
    assert s["status"] == "degraded"
    assert any("command frames" in r and "wrong crc" in r for r in s["verdict"]["reasons"])
    injected = s["faults"]["injected_frames"]
    assert injected["to_ecu"]["corrupted"] > 0 and injected["to_bench"]["corrupted"] > 0
    # every frame corrupted on its way to the bench was caught by the bench's CRC check
    bench_crc = sum(c.get("wrong_crc", 0) for c in s["can"]["e2e"].values())
    assert bench_crc == injected["to_bench"]["corrupted"]
    # and every one on its way to the ECU by the ECU's, unless the ECU refused it before
    # its CRC check as stale (it waited too long in the socket: docs/can.md, "Receiving")
    ecu_counts = s["ecu"]["counters"]
    ecu_crc = sum(c.get("wrong_crc", 0) for c in ecu_counts.values())
    stale = s["ecu"]["rejected"]["by_message"].get("Sensors", {}).get("stale_input", 0)
    assert ecu_crc <= injected["to_ecu"]["corrupted"] <= ecu_crc + stale
    # the ECU answered only frames that passed: never more commands than good Sensors frames
    assert ecu_counts["CurrentCommand"]["tx"] <= ecu_counts["Sensors"]["rx"] - \
        ecu_counts["Sensors"]["wrong_crc"] + s["ecu"]["failsafe_commands"]
    a = _summary(tmp_path / "clean")["metrics"]["body_acc_rms"]
    b = s["metrics"]["body_acc_rms"]
    assert b == pytest.approx(a, rel=0.10)


def _start_long_run(out):
    """Start a 30 s real-time run; return once it has flushed its first channels."""
    proc = subprocess.Popen([sys.executable, "-m", "hil.cli", *BASE, "--duration", "30",
                             "--compare", "none", "--out", str(out)], cwd=REPO,
                            env=dict(os.environ, PYTHONPATH=str(REPO)), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not (out / "channels.f64").exists() or (out / "channels.f64").stat().st_size == 0:
        assert time.monotonic() < deadline and proc.poll() is None
        time.sleep(0.05)
    return proc


def test_sigint_leaves_a_complete_folder_up_to_the_interrupt(tmp_path):
    out = tmp_path / "int"
    proc = _start_long_run(out)
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr[-2000:]
    s = _summary(out)
    assert s["status"] == "stopped" and s["verdict"]["stopped_by"] == "user"
    assert "interrupted_at" in s
    last_t = load_channels(out)["t"][-1]
    assert 0.5 < last_t < 29
    assert abs(last_t - s["interrupted_at_sim_s"]) <= 0.1
    frames = (out / "candump.log").read_text().splitlines()
    assert len(frames) == s["can"]["trace_frames"] > 0


def test_second_sigint_stops_at_once_and_the_folder_stays_readable(tmp_path):
    out = tmp_path / "int2"
    proc = _start_long_run(out)
    proc.send_signal(signal.SIGINT)
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=60)
    ch = load_channels(out)
    assert ch["t"].size > 0 and np.all(np.diff(ch["t"]) > 0)
    assert (out / "summary.json").exists()
