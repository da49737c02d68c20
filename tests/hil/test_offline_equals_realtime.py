"""Offline and real time differ only by timing: with every frame through the DBC's scaling
offline, the same seeded sensors, and a real-time bench that waits for each answer
(``--catch-up lockstep``), an ECU process over CAN gives the very numbers of the offline
run, channel by channel, to the last digit."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import can
import numpy as np
import pytest

from can_protocol import FrameCodec
from hil.record.channels import load_channels

REPO = Path(__file__).resolve().parents[2]
WALL_CLOCK = {"cmd_age"}  # the age of the held command is wall-clock time in real time


def _run_cli(args, timeout=180):
    return subprocess.run([sys.executable, "-m", "hil.cli", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=REPO,
                          env=dict(os.environ, PYTHONPATH=str(REPO)))


def lockstep_broken(folder: Path) -> int:
    """Sensors frames that left before the answer to the previous one came back, read from
    the run's CAN trace (a frame lost on the bus or a wait that timed out shows here)."""
    codec = FrameCodec()
    sensors, command = codec.frame_id("Sensors"), codec.frame_id("CurrentCommand")
    awaited, broken = None, 0
    for msg in can.LogReader(folder / "candump.log"):
        if msg.arbitration_id == sensors:
            broken += awaited is not None
            awaited = codec.counter_of(msg)
        elif (msg.arbitration_id == command and awaited is not None
              and codec.decode_payload("CurrentCommand", msg.data)["sensor_counter"] == awaited):
            awaited = None
    return broken


def realtime_in_lockstep(common: list[str], folder: Path, attempts: int = 3) -> Path:
    """A lockstep real-time run whose trace shows every tick waited for its answer; a run
    that a lost frame or a stall beyond the wait broke is repeated (at most ``attempts``)."""
    for i in range(attempts):
        out = folder / f"rt{i}"
        # a long watchdog: a stall of this shared machine (up to 0.2 s) delays the lockstep
        rt = _run_cli([*common, "--catch-up", "lockstep", "--watchdog-ms", "200",
                       "--accept-degraded", "--out", str(out)])
        assert rt.returncode == 0, rt.stderr[-2000:]
        if lockstep_broken(out) == 0:
            return out
    pytest.fail(f"no real-time run of {attempts} kept the lockstep (see {folder})")


@pytest.mark.realtime
@pytest.mark.parametrize("sensor_model", ["perfect", "typical"])
def test_offline_and_realtime_agree_to_the_last_digit(tmp_path, sensor_model):
    common = ["--road", "bump", "--duration", "2", "--quiet", "--no-plots", "--compare",
              "none", "--sensor-model", sensor_model]
    off = _run_cli([*common, "--offline", "--out", str(tmp_path / "off")])
    assert off.returncode == 0, off.stderr[-2000:]
    rt = realtime_in_lockstep(common, tmp_path)
    s = json.loads((rt / "summary.json").read_text())
    assert s["can"]["failsafe_ticks"] == 0
    s_off = json.loads((tmp_path / "off" / "summary.json").read_text())
    assert s_off["offline"]["loop"] == "compiled"  # against the real-time run's Python ticks
    assert s_off.get("sensors") == s.get("sensors")  # the same sensors, the same counts
    a, b = load_channels(tmp_path / "off"), load_channels(rt)
    assert set(a) == set(b)
    for name in sorted(set(a) - WALL_CLOCK):
        first = np.flatnonzero(a[name] != b[name])
        assert first.size == 0, (name, int(first[0]))
    # the run did something: the command moved and the sensors saw the bump
    assert np.ptp(a["current"]) > 0.5 and np.ptp(a["body_acc_meas"]) > 1.0


def test_offline_without_frame_scaling_differs_only_by_the_dbc_steps(tmp_path):
    common = ["--road", "bump", "--duration", "2", "--quiet", "--no-plots", "--compare",
              "none", "--offline"]
    scaled = _run_cli([*common, "--out", str(tmp_path / "s")])
    plain = _run_cli([*common, "--no-frame-scaling", "--out", str(tmp_path / "p")])
    assert scaled.returncode == 0 and plain.returncode == 0, scaled.stderr + plain.stderr
    a, b = load_channels(tmp_path / "s"), load_channels(tmp_path / "p")
    assert not np.array_equal(a["current"], b["current"])
    # the scaled run's commands sit on the DBC's grid (0.1 mA, 0.1 N s/m); the plain one's not
    assert np.allclose(a["current"] * 1e4, np.round(a["current"] * 1e4), atol=1e-6)
    assert not np.allclose(b["current"] * 1e4, np.round(b["current"] * 1e4), atol=1e-6)
    # and the two runs stay close: the scaling is a small effect
    rel = np.sqrt(np.mean((a["body_acc"] - b["body_acc"]) ** 2)) / np.sqrt(
        np.mean(b["body_acc"] ** 2))
    assert rel < 0.02
