"""Whole runs of the bench: offline in one process, and real time with the ECU over CAN."""

import json
import os
import subprocess
import sys
from pathlib import Path

import can
import numpy as np
import pytest
from asammdf import MDF

from hil.config import RunConfig
from hil.record.channels import load_channels
from hil.run import execute

REPO = Path(__file__).resolve().parents[2]
SUMMARY_KEYS = ["metrics.body_acc_rms", "metrics.body_acc_peak", "metrics.tire_load_rms",
                "metrics.sws_rms", "metrics.flutter_per_s", "realtime.rate_hz",
                "realtime.ticks", "realtime.overruns", "realtime.lateness_us.p50",
                "realtime.lateness_us.p99", "realtime.lateness_us.p999",
                "realtime.lateness_us.max", "can.frames_sent", "can.frames_received", "mode",
                "baseline.metrics.body_acc_rms", "baseline.change_percent.body_acc_rms"]


def _get(d, dotted):
    for part in dotted.split("."):
        d = d[part]
    return d


def _run_cli(args, timeout=120):
    return subprocess.run([sys.executable, "-m", "hil.cli", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=REPO,
                          env=dict(os.environ, PYTHONPATH=str(REPO)))


def test_offline_bump_mixed_beats_passive(tmp_path):
    cfg = RunConfig(offline=True, damper="ideal", sensors="ideal", out=tmp_path / "run",
                    plots=False, quiet=True)
    s = execute(cfg, say=lambda _: None)
    assert s["status"] == "completed" and s["mode"] == "offline"
    assert s["ticks_recorded"] == 5000
    ch = load_channels(tmp_path / "run")
    # simulated time is exactly ticks x step
    assert ch["t"][-1] == pytest.approx(5.0, abs=1e-9)
    assert s["metrics"]["body_acc_rms"] < s["baseline"]["metrics"]["body_acc_rms"]
    assert s["baseline"]["change_percent"]["body_acc_rms"] < -10


@pytest.mark.realtime
def test_realtime_bump_run_over_udp_multicast(tmp_path):
    out = tmp_path / "rt"
    res = _run_cli(["--road", "bump", "--out", str(out), "--quiet"])
    # 0 completed, 3 degraded (a stall of a shared machine); the verdict has its own tests
    assert res.returncode in (0, 3), res.stderr[-2000:]
    for name in ("summary.json", "channels.mf4", "candump.log", "ecu.log", "time_histories.png",
                 "lateness.png", "timing.npz"):
        assert (out / name).exists(), name
    assert not (out / "channels.f64").exists()  # one full-rate copy: the MDF4
    s = json.loads((out / "summary.json").read_text())
    for key in SUMMARY_KEYS:
        _get(s, key)
    assert s["mode"] == "realtime" and s["status"] == ("completed", "degraded")[res.returncode > 0]
    assert s["realtime"]["ticks"] == 5000
    assert s["can"]["interface"] == "udp_multicast"
    frames = list(can.LogReader(out / "candump.log"))
    assert len(frames) == s["can"]["frames_sent"] + s["can"]["frames_received"]
    assert s["can"]["frames_sent"] >= 5000
    # the ECU answered (nearly) every tick: failsafe only if it was slow
    assert s["can"]["commands_used"] > 0.95 * 5000
    assert "Table" not in res.stdout  # the report is a table row, not a title
    assert "RMS body acceleration" in res.stdout


@pytest.mark.realtime
def test_offline_and_realtime_agree_within_5_percent(tmp_path):
    common = ["--road", "bump", "--quiet", "--no-plots", "--compare", "none"]
    off = _run_cli([*common, "--offline", "--out", str(tmp_path / "off")])
    assert off.returncode == 0, off.stderr[-2000:]
    # the metrics are compared, not the real-time quality of a shared machine
    rt = _run_cli([*common, "--accept-degraded", "--out", str(tmp_path / "rt")])
    assert rt.returncode == 0, rt.stderr[-2000:]
    a = json.loads((tmp_path / "off" / "summary.json").read_text())["metrics"]
    b = json.loads((tmp_path / "rt" / "summary.json").read_text())["metrics"]
    assert b["body_acc_rms"] == pytest.approx(a["body_acc_rms"], rel=0.05)


@pytest.mark.realtime
def test_a_skipping_run_never_starts_a_tick_a_period_late_and_counts_what_it_dropped(tmp_path):
    out = tmp_path / "skip"
    res = _run_cli(["--road", "bump", "--duration", "2", "--quiet", "--no-plots", "--compare",
                    "none", "--overrun-strategy", "skip", "--floor", "1", "--accept-degraded",
                    "--out", str(out)])
    assert res.returncode == 0, res.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    rt = summary["realtime"]
    assert rt["overrun_strategy"] == "skip" and rt["ticks"] == 2000
    # every overrun of a skipping loop is a dropped sampling instant, and the plant is behind
    # wall clock by exactly those periods; no tick (the run's or the floor's: it uses the
    # run's strategy) starts a whole period after its instant
    assert rt["skipped_instants"] == rt["overruns"]
    assert rt["behind_wall_clock_s"] == pytest.approx(rt["skipped_instants"] / 1000.0)
    assert rt["longest_skip_s"] <= rt["behind_wall_clock_s"]
    assert rt["lateness_us"]["max"] < 1000.0
    floor = rt["floor"]  # 1 s before the run and 1 s after it, on each of the two CPUs
    assert floor["lateness_us"]["max"] < 1000.0 and floor["ticks"] == 2000
    for part in (floor, floor["ecu_cpu"]):
        assert part["before"]["ticks"] == part["after"]["ticks"] == 1000
        assert part["overruns"] == part["before"]["overruns"] + part["after"]["overruns"]
    # what the hypervisor took from each CPU in the floor windows, beside the run's
    for part, role in ((floor, "bench"), (floor["ecu_cpu"], "ecu")):
        assert part["steal_s"] == pytest.approx(
            part["before"]["steal_s"] + part["after"]["steal_s"]) and part["steal_s"] >= 0
        assert role in rt["platform_s"]
    assert f"steal {floor['steal_s']:g} s of its 2 s (the run's: " in res.stdout
    assert f"pinned to CPU {floor['ecu_cpu']['cpu']}" not in summary["realtime_setup"]
    assert max(floor["ecu_cpu"][w]["lateness_us"]["max"] for w in ("before", "after")) < 1000.0
    timing = np.load(out / "timing.npz")
    assert timing["lateness_ns"].size == 2000 and timing["lateness_ns"].max() < 1_000_000
    # per tick, the instants dropped before it: they add up to the summary's count
    assert int(timing["dropped_instants"].sum()) == rt["skipped_instants"]


@pytest.mark.parametrize("args, words", [
    (["--rate", "0"], "--rate must be > 0"),
    (["--rate", "1e6"], "above the maximum"),
    (["--duration", "-1"], "--duration must be > 0"),
    (["--road", "moon"], "unknown --road 'moon'; choose one of bump, iso8608"),
    (["--controller", "magic"], "unknown --controller"),
    (["--road", "iso8608", "--road-class", "Z"], "class"),
    (["--fmu", "/nonexistent.fmu"], "does not exist"),
    (["--interface", "nosuchbus"], "unknown CAN interface"),
    (["--catch-up-lag", "8"], "--catch-up-lag must be 0..7 frames"),
    (["--overrun-strategy", "drop"], "invalid choice: 'drop'"),
])
def test_bad_options_give_one_line_and_exit_code_2(args, words, tmp_path):
    res = _run_cli([*args, "--out", str(tmp_path / "x")], timeout=60)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hil-run: error:"), res.stderr
    assert words in lines[0]


def test_output_folder_not_writable(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    (ro / "file").write_text("")
    res = _run_cli(["--out", str(ro / "file" / "sub")], timeout=60)
    assert res.returncode == 2 and "not writable" in res.stderr


def test_channels_are_recorded_with_units(tmp_path):
    cfg = RunConfig(offline=True, damper="ideal", sensors="ideal", out=tmp_path / "u",
                    duration=0.5, compare=None, plots=False, channels_csv=True)
    execute(cfg, say=lambda _: None)
    mdf = MDF(tmp_path / "u" / "channels.mf4")
    assert mdf.get("body_acc").unit == "m/s2" and mdf.get("tire_load").unit == "N"
    assert mdf.get("body_acc").samples.shape == (500,)
    header = (tmp_path / "u" / "channels.csv").read_text().splitlines()[0]
    assert "body_acc [m/s2]" in header and "tire_load [N]" in header
    data = np.loadtxt(tmp_path / "u" / "channels.csv", delimiter=",", skiprows=1)
    assert data.shape[0] == 500
