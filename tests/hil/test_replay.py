"""``hil-run replay``: a recorded run replayed to the ECU that made it is identical, from
candump and from MDF4, in-process and to a real ecu-run process over UDP multicast; another
control law differs where it should; tolerances, the pairing, the clock and bad input."""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import can
import pytest

from can_protocol import ECU_STATES, FrameCodec
from hil.replay.answers import pair_answers
from hil.replay.clock import ecu_clock

REPO = Path(__file__).resolve().parents[2]
ENV = dict(os.environ, PYTHONPATH=str(REPO))


def _hil(*args, timeout=180):
    return subprocess.run([sys.executable, "-m", "hil.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, cwd=REPO, env=ENV)


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    """A 2 s real-time bump run, the ECU in its own process over UDP multicast."""
    out = tmp_path_factory.mktemp("replay") / "run"
    res = _hil("--duration", 2, "--compare", "none", "--no-plots", "--quiet",
               "--trace-format", "mf4", "--out", out)
    assert res.returncode in (0, 3), res.stderr[-2000:]  # 3: degraded by a busy machine
    return out


def _report(folder):
    return json.loads((Path(folder) / "replay.json").read_text())


@pytest.mark.realtime
@pytest.mark.parametrize("trace", ["candump.log", "trace.mf4"])
def test_replaying_a_run_to_its_own_ecu_is_identical(run_folder, trace, tmp_path):
    res = _hil("replay", run_folder, "--trace", run_folder / trace, "--out", tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "replay identical" in res.stdout
    r = _report(tmp_path)
    assert r["verdict"] == "identical" and r["first_mismatch"] is None
    assert r["sensor_frames"] >= 2000 and r["answered"]["replayed"] == r["answered"]["recorded"]
    assert r["largest_difference"]["current"]["value"] == 0.0
    rows = (tmp_path / "replay.csv").read_text().splitlines()
    assert len(rows) == r["sensor_frames"] + 1


@pytest.mark.realtime
def test_another_controller_differs_and_a_wide_tolerance_accepts_it(run_folder, tmp_path):
    res = _hil("replay", run_folder, "--controller", "sh-add", "--out", tmp_path / "d")
    assert res.returncode == 1, res.stdout + res.stderr
    r = _report(tmp_path / "d")
    assert r["verdict"] == "different" and r["controller"] == "sh-add"
    first = r["first_mismatch"]
    assert first["recorded"] != first["replayed"] and first["t_s"] < 2.0
    assert r["largest_difference"]["c_demand"]["value"] > 100.0  # N.s/m
    # the damping range is 1200..3500 N.s/m and the current 0..3.5 A: nothing differs more
    res = _hil("replay", run_folder, "--controller", "sh-add", "--tolerance", "c_demand=2300",
               "--tolerance", "current=3.5", "--out", tmp_path / "t")
    assert res.returncode == 0, res.stdout + res.stderr
    assert _report(tmp_path / "t")["verdict"] == "within tolerance"


@pytest.mark.realtime
def test_each_replay_writes_into_a_folder_of_its_own(run_folder, tmp_path):
    before = sorted(p.name for p in run_folder.iterdir())
    beside = [run_folder.with_name(f"{run_folder.name}_replay{n}") for n in ("", "_2")]
    for folder in beside:
        shutil.rmtree(folder, ignore_errors=True)
    for folder in beside:  # the second replay does not overwrite the first
        res = _hil("replay", run_folder)
        assert res.returncode == 0, res.stdout + res.stderr
        assert f"report: {folder / 'replay.json'}" in res.stdout
        assert _report(folder)["verdict"] == "identical"
    assert sorted(p.name for p in run_folder.iterdir()) == before  # the run left as it was
    used = tmp_path / "used"
    used.mkdir()
    (used / "old.txt").write_text("another replay's file")
    for out, words in ((used, "is not empty"), (run_folder, "holds the run being replayed")):
        res = _hil("replay", run_folder, "--out", out, timeout=60)
        assert res.returncode == 2 and res.stderr.count("\n") == 1 and words in res.stderr
    assert (used / "old.txt").is_file() and not (used / "replay.json").exists()
    res = _hil("replay", run_folder, "--out", used, "--overwrite")
    assert res.returncode == 0, res.stdout + res.stderr
    assert sorted(p.name for p in used.iterdir()) == ["replay.csv", "replay.json"]


@pytest.mark.realtime
def test_replay_to_an_external_ecu_process_over_udp_multicast(run_folder, tmp_path):
    """A real ecu-run process answers the replayed frames exactly as the recorded ECU did.
    A pause of this shared VM of more than 8 ms holds the ECU up (the frames of that time are
    refused as stale: answers missing, then the estimator restarts), whatever the code does,
    so up to 3 replays, each to a fresh ECU process, for one without such a pause (it failed
    CI once so on 2026-12-15: 43 answers missing from t = 1.694 s; 3 of 3 passed alone)."""
    for attempt in range(3):
        group = f"239.74.{random.randint(1, 254)}.{random.randint(1, 254)}"
        port = random.randint(43200, 43999)  # python-can's options reach the replay's bus
        ecu = subprocess.Popen([sys.executable, "-m", "ecu.cli", "--interface",
                                "udp_multicast", "--channel", group, "--realtime", "70",
                                "--bus-kwargs", f"port={port}"],
                               cwd=REPO, env=ENV, stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True)
        out = tmp_path / f"replay{attempt}"
        try:
            for line in ecu.stdout:
                if "ready" in line:
                    break
            res = _hil("replay", run_folder, "--ecu", "external", "--interface",
                       "udp_multicast", "--channel", group, "--bus-kwargs", f"port={port}",
                       "--out", out)
        finally:
            ecu.send_signal(signal.SIGKILL)
            ecu.wait(10)
        if res.returncode == 0:
            break
    assert res.returncode == 0, res.stdout + res.stderr
    r = _report(out)
    assert r["verdict"] == "identical" and r["ecu"] == "external"
    assert r["bus"]["bus_kwargs"] == {"port": port} and r["bus"]["channel"] == group


def _frames(codec, plan):
    """Frames from a plan of ("S", t) sensors and ("C", t, echo, state) commands."""
    out = []
    for item in plan:
        if item[0] == "S":
            msg = codec.encode("Sensors", {"body_acc": 0.1, "wheel_acc": 0.0,
                                           "susp_defl": 0.0})
        else:
            msg = codec.encode("CurrentCommand", {"current": 1.0, "c_demand": 2000.0,
                                                  "sensor_counter": item[2],
                                                  "sensor_crc": 0,  # pairing reads the counter
                                                  "ecu_state": ECU_STATES[item[3]],
                                                  "sensors_ideal": 0})
        msg.timestamp = item[1]
        out.append(msg)
    return out


def test_pairing_by_the_echoed_counter():
    codec = FrameCodec()
    frames = _frames(codec, [("S", 0.000), ("S", 0.001), ("C", 0.0011, 1, "normal"),
                             ("C", 0.0012, 0, "normal"), ("C", 0.0013, 0, "normal"),
                             ("S", 0.030), ("C", 0.021, 1, "failsafe")])
    a = pair_answers(((m.timestamp, m) for m in frames), codec)
    assert [x is not None for x in a.answers] == [True, True, False]  # a late answer pairs
    assert a.unpaired_commands == 1 and a.failsafe_commands == 1
    bad = frames[2]
    bad.data = bytearray(bad.data)
    bad.data[0] ^= 0xFF  # the CRC byte
    assert pair_answers([(0.0, frames[0]), (0.1, bad)], codec).corrupt_commands == 1


def test_clock_keeps_only_the_gaps_the_ecu_saw():
    codec = FrameCodec()
    # S0 answered; a 25 ms gap with no failsafe; S1 answered; a 19 ms gap with a failsafe
    # command echoing S1's counter (1); S2
    frames = _frames(codec, [("S", 0.0), ("C", 0.0001, 0, "normal"), ("S", 0.025),
                             ("C", 0.0251, 1, "normal"), ("C", 0.040, 1, "failsafe"),
                             ("S", 0.044), ("C", 0.0441, 2, "normal")])
    t = ecu_clock(frames, codec, watchdog_s=0.020)
    assert t[2] - t[0] == pytest.approx(0.010)  # shortened to half the watchdog
    assert t[5] - t[2] == pytest.approx(0.021)  # made longer than the watchdog
    assert t[1] - t[0] == pytest.approx(0.0001)


def test_bad_input_gives_one_line_and_exit_code_2(tmp_path):
    res = _hil("replay", tmp_path / "nowhere", timeout=60)
    assert res.returncode == 2 and res.stderr.count("\n") == 1, res.stderr
    assert "does not exist" in res.stderr
    off = tmp_path / "off"
    off.mkdir()
    (off / "summary.json").write_text(json.dumps({"status": "completed", "mode": "offline",
                                                  "config": {}}))
    res = _hil("replay", off, timeout=60)
    assert res.returncode == 2 and "offline run" in res.stderr
    rt = tmp_path / "rt"
    rt.mkdir()
    (rt / "summary.json").write_text(json.dumps({"status": "completed", "mode": "realtime",
                                                 "config": {}}))
    (rt / "candump.log").write_text("this is not a candump log\n")
    res = _hil("replay", rt, timeout=60)
    assert res.returncode == 2 and res.stderr.count("\n") == 1, res.stderr
    res = _hil("replay", rt, "--tolerance", "speed=1", timeout=60)
    assert res.returncode == 2 and "--tolerance" in res.stderr
    with can.CanutilsLogWriter(rt / "candump.log", channel="vcan0") as w:
        w.on_message_received(can.Message(arbitration_id=0x300, data=bytes(8)))
    res = _hil("replay", rt, timeout=60)
    assert res.returncode == 2 and "no Sensors frames" in res.stderr
