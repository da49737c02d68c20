"""The bench under attack over python-can's UDP multicast: an intruder process beside a real
run (hil-run spawning ecu-run, the bus monitor listening), SecOC off and on.

The intruder (tools/can_intruder.py) sends, one kind after the other: commands with a bad
CRC, with a valid CRC and a counter jump, of a wrong length, of 6.5535 A (valid CRC, in
sequence), replays of recorded genuine commands, Sensors frames spoofed to the ECU (valid
CRC, the bench's next counter; half of them 60 g), classic frames when the run is secured,
and last a bounded flood of a foreign ID. What must hold:

- the period: every planned tick runs; while the flood lasts (and half a second after) 99 %
  of the ticks take less than ``P99_TICK_S`` and none more than ``MAX_TICK_S`` (the
  unprotected bench spent 5.1 s in one tick of a flood; what a flood can add to a tick is
  the read budget, a quarter of the period, or the 20 ms a late tick waits for the ECU; the
  rest of the bound is room for stalls that other jobs cause on this shared 2-CPU machine,
  seen up to 0.34 s in runs without any flood);
- no forged or replayed value is ever applied (tools/attack_check.py, from the trace, the
  channels and the intruder's log);
- every forged frame is counted by kind, on the node it was meant for;
- the run recovers once the flood is over: the bench is back on the ECU's commands within
  ``RECOVERY_S`` and stays there (but for stalls of the machine) to the end.
"""

from __future__ import annotations

import json
import os
import random
import secrets
import subprocess
import sys
from pathlib import Path

import can
import numpy as np
import pytest

from can_protocol import BENCH_STATES, FrameCodec
from hil.record.channels import load_channels

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tools"))
import attack_check  # noqa: E402

pytestmark = [pytest.mark.realtime, pytest.mark.slow]

DURATION = 6.0  # s: the plan ends at ~2 s, the flood by ~3 s, the rest is recovery
RATE = 1000.0
GAP = 0.02  # s between injections
FLOOD = 40_000  # frames of ID 0x555 at most, in 1 s at most
MAX_TICK_S = 0.5  # the longest a tick may take during the flood
P99_TICK_S = 0.005
RECOVERY_S = 1.0
TO_BENCH = ("bad_crc", "counter_jump", "wrong_dlc", "overcurrent", "replay", "classic")


def _env() -> dict:
    return dict(os.environ, PYTHONPATH=str(REPO))


def _attacked(folder: Path, secured: bool) -> dict:
    """One run with the intruder beside it; everything the checks need."""
    folder.mkdir(parents=True)
    group = f"239.74.{random.randint(1, 254)}.{random.randint(1, 254)}"
    extra = []
    if secured:
        key = folder / "key.hex"
        key.write_text(secrets.token_hex(16) + "\n")
        key.chmod(0o600)  # a key file others can read is refused
        extra = ["--secoc", str(key)]
    log = folder / "intruder.jsonl"
    intruder = subprocess.Popen(
        [sys.executable, str(REPO / "tools" / "can_intruder.py"), "--interface",
         "udp_multicast", "--channel", group, "--gap", str(GAP), "--flood-frames", str(FLOOD),
         "--log", str(log), "--arm-timeout", "90"],
        env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    run = folder / "run"
    res = subprocess.run(
        [sys.executable, "-m", "hil.cli", "--interface", "udp_multicast", "--channel", group,
         "--road", "bump", "--duration", str(DURATION), "--rate", str(RATE), "--compare",
         "none", "--no-plots", "--quiet", "--out", str(run), *extra],
        env=_env(), capture_output=True, text=True, timeout=240, cwd=REPO)
    out, err = intruder.communicate(timeout=120)
    assert intruder.returncode == 0, err[-2000:]
    assert "Traceback" not in res.stderr, res.stderr[-3000:]
    summary = json.loads((run / "summary.json").read_text())
    report = attack_check.check_run(run, log, summary["step_s"],
                                    summary["config"]["ecu"]["watchdog_s"])
    sent = attack_check.read_intruder_log(log)[1]["summary"]
    return {"summary": summary, "report": report, "sent": sent, "run": run, "log": log,
            "stderr": res.stderr}


@pytest.fixture(scope="module")
def plain(tmp_path_factory) -> dict:
    return _attacked(tmp_path_factory.mktemp("attack") / "plain", secured=False)


@pytest.fixture(scope="module")
def secured(tmp_path_factory) -> dict:
    return _attacked(tmp_path_factory.mktemp("attack") / "secured", secured=True)


def _rejected(got: dict, node: str, message: str) -> dict:
    part = got["summary"]["can"] if node == "bench" else got["summary"]["ecu"]
    return part["rejected"]["by_message"].get(message, {})


@pytest.mark.parametrize("which", ["plain", "secured"])
def test_the_run_keeps_its_period_and_applies_nothing_forged(which, request):
    got = request.getfixturevalue(which)
    s, report = got["summary"], got["report"]
    assert s["realtime"]["ticks"] == round(DURATION * RATE) == report.ticks
    start, end = attack_check.flood_window(got["log"])
    at = np.array(attack_check.tick_wall_times(got["run"]))
    exec_s = np.load(got["run"] / "timing.npz")["exec_ns"] * 1e-9
    during = exec_s[(at >= start) & (at <= end + 0.5)]
    assert during.size > 100  # the flood lasted over a hundred ticks
    assert during.max() < MAX_TICK_S and np.percentile(during, 99) < P99_TICK_S
    assert report.violations == []
    # the intruder's frames all reached the bench and are in its trace, refused
    assert report.forged_received == sum(got["sent"][k] for k in TO_BENCH) > 0, (
        got["run"], got["sent"], s["can"]["rejected"])
    assert s["can"]["command_frames_rejected"] >= report.forged_received


@pytest.mark.parametrize("which", ["plain", "secured"])
def test_the_flood_is_counted_and_the_run_recovers(which, request):
    got = request.getfixturevalue(which)
    s, can_part = got["summary"], got["summary"]["can"]
    assert 1000 < got["sent"]["flood"] <= FLOOD
    monitor = can_part["bus_monitor"]
    flood = got["sent"]["flood"]
    assert 0 < monitor["foreign_ids"]["0x555"] <= flood  # the listener's share of the flood
    assert 0 < can_part["rejected"]["foreign_ids"]["0x555"] <= flood  # read in the tick
    assert isinstance(can_part["receive"]["socket_drops"], int)
    assert s["ecu"]["rejected"]["foreign_ids"]["0x555"] <= flood
    failsafe = load_channels(got["run"])["failsafe"]
    at = np.array(attack_check.tick_wall_times(got["run"]))
    after = failsafe[at > attack_check.flood_window(got["log"])[1]]
    back = int(np.argmax(after == 0.0))  # the first tick on the ECU's commands again
    assert after[back] == 0.0 and back < RECOVERY_S * RATE, "no recovery after the flood"
    assert after[back:].mean() < 0.2


@pytest.mark.parametrize("which", ["plain", "secured"])
def test_a_flood_that_crowds_the_ecu_out_is_no_completed_run(which, request):
    s = request.getfixturevalue(which)["summary"]
    if s["can"]["failsafe_ticks"] == 0:
        pytest.skip("the ECU's answers were not crowded out this time: nothing to judge")
    assert s["status"] != "completed"


def test_every_forged_frame_is_counted_by_kind_without_secoc(plain):
    sent = plain["sent"]
    cmd = _rejected(plain, "bench", "CurrentCommand")
    assert cmd["wrong_crc"] == sent["bad_crc"]
    assert cmd["wrong_length"] == sent["wrong_dlc"]
    assert 1 <= cmd["implausible"] <= sent["overcurrent"]  # in sequence: the range stops it
    assert "stop_reason" not in plain["summary"]  # the 6.5535 A never reached the plant
    assert cmd["wrong_sequence"] >= sent["counter_jump"]
    # the spoofed Sensors: seen by the bench on its own ID; at the ECU each is a second
    # sender (the bench's own frame of that counter comes after it): the first may be
    # answered, then the ECU trusts no Sensors frame until the spoofs are over, and the
    # bench refuses the answers (they answer no frame it sent, or come while it distrusts)
    assert _rejected(plain, "bench", "Sensors") == {"own_id": sent["spoof_sensors"]}
    ecu = plain["summary"]["ecu"]
    seen = ecu["intrusion"]["Sensors"]
    assert 1 <= seen["marks"]["duplicate_counter"]["count"] <= sent["spoof_sensors"]
    assert ecu["untrusted_entries"] == seen["entries"] >= 1
    assert plain["report"].answers_to_unknown_sensors <= seen["entries"]
    assert cmd.get("echo_unknown", 0) + cmd.get("untrusted", 0) >= (
        plain["report"].answers_to_unknown_sensors)
    # the ECU heard every forged command on its own ID
    assert _rejected(plain, "ecu", "CurrentCommand") == {
        "own_id": sum(sent[k] for k in TO_BENCH)}
    assert ecu["intrusion"]["CurrentCommand"]["marks"]["own_id"]["count"] == sum(
        sent[k] for k in TO_BENCH)
    # the counter jumps are a second sender on the commands' ID (resyncs do happen here: the
    # flood crowds the ECU out for longer than the E2E timeout, and its sequence comes back)
    assert plain["summary"]["can"]["intrusion"]["CurrentCommand"]["marks"]["interleaved"]
    # the E2E layer's counts agree with the bench's record of refusals
    e2e = plain["summary"]["can"]["e2e"]["CurrentCommand"]
    assert e2e["wrong_crc"] == cmd["wrong_crc"] and e2e["wrong_length"] == cmd["wrong_length"]


def test_with_secoc_no_forged_frame_is_accepted_on_either_node(secured):
    sent, s = secured["sent"], secured["summary"]
    cmd = _rejected(secured, "bench", "CurrentCommand")
    # forged in the SecOC layout with a correct CRC, counter and echo, a fresh FV, no key
    assert cmd["bad_mac"] == sent["bad_crc"] + sent["counter_jump"] + sent["overcurrent"]
    assert cmd["not_secured"] == sent["wrong_dlc"] + sent["classic"] > 0
    assert cmd.get("replayed", 0) + cmd.get("untimely", 0) == sent["replay"] > 0
    assert "wrong_crc" not in cmd and "implausible" not in cmd  # nothing got past the MAC
    ecu_sensors = _rejected(secured, "ecu", "Sensors")  # (the flood makes genuine ones late)
    assert ecu_sensors["bad_mac"] == sent["spoof_sensors"] and "implausible" not in ecu_sensors
    assert secured["report"].answers_to_unknown_sensors == 0  # the ECU answered no spoof
    assert cmd.get("echo_unknown", 0) == 0
    sensors_sent = s["can"]["e2e"]["Sensors"]["tx"]
    assert s["ecu"]["sensor_frames"] <= sensors_sent
    assert s["ecu"]["secoc"]["bad_mac"] == sent["spoof_sensors"]
    assert s["can"]["secoc"]["authentic"] >= s["can"]["command_frames_accepted"] > 0


@pytest.mark.parametrize("which", ["plain", "secured"])
def test_the_verdict_names_the_intrusion_and_which_node_saw_it(which, request):
    s = request.getfixturevalue(which)["summary"]
    assert s["status"] == "degraded"
    reasons = " | ".join(s["verdict"]["reasons"])
    assert "another sender on the ECU's own ID CurrentCommand 0x100 (heard by the ECU)" in reasons
    assert "another sender on the bench's own ID Sensors 0x110 (heard by the bench)" in reasons
    if which == "plain":
        assert "another sender on CurrentCommand 0x100 (seen by the bench" in reasons
        assert "another sender on Sensors 0x110 (seen by the ECU: duplicate counter" in reasons
    else:
        assert "SecOC refused at the bench: CurrentCommand bad MAC" in reasons
        assert "SecOC refused at the ECU: Sensors bad MAC" in reasons


@pytest.mark.parametrize("which", ["plain", "secured"])
def test_the_last_heartbeat_carries_the_real_count(which, request):
    got = request.getfixturevalue(which)
    codec = FrameCodec()
    status = [m for m in can.LogReader(got["run"] / "candump.log")
              if m.arbitration_id == codec.frame_id("BenchStatus") and not m.is_rx]
    last = codec.decode_payload("BenchStatus", bytes(status[-1].data[:8]))
    assert last["bench_state"] == BENCH_STATES["done"]
    assert last["cmd_e2e_errors"] == min(got["summary"]["can"]["command_frames_rejected"], 255)
