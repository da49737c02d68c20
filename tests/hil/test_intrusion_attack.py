"""A second sender who knows the DBC and E2E, over python-can's UDP multicast between real
processes (hil-run spawning ecu-run, the intruder tools/can_intruder.py): the burst (three
commands with the counter 8 ahead: a resync once), the spoof (Sensors with the bench's next
counter, plausible but extreme) and the race (a command answering the newest Sensors frame
before the ECU does), each with and without SecOC, against a clean run of the same settings.

What must hold (issue 33, docs/can.md "A second sender"):

- no forged value beyond the failsafe is applied: every applied command is a genuine answer
  or the failsafe (tools/attack_check.py, from the trace), the forged currents never appear,
  and once the attack is over the applied current is the clean run's again (a poisoned ECU
  estimator would show here: the spoof once left 3.1-3.5 A applied with the car at rest);
- the attacked run is ``degraded`` (exit 3) with the intrusion named, and which node saw it;
- the clean run is ``completed``, its bus without a mark.
"""

from __future__ import annotations

import json
import os
import random
import secrets
import subprocess
import sys
from pathlib import Path

import pytest

from hil.config import flat_config

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tools"))
import attack_check  # noqa: E402
import can_intruder  # noqa: E402

pytestmark = [pytest.mark.realtime, pytest.mark.slow]

DURATION = 4.0  # s: the attack from about 0.6 s to 1.4 s of the ticks (after 1 s standstill)
RATE = 1000.0
GAP = 0.02  # s between injections
#: the intruder arms at the first command, 1 s of standstill before tick 0: slot 80 of 20 ms
PLAN = {"burst": "burst:80:40", "spoof": "spoof:80:40", "race": "race:80:40"}
#: After the last injection: trust back (32 ticks), the car back at rest after the bump (the
#: failsafe ticks send the plant along another path for a while: 0.3 A apart for 0.7 s)
SETTLE_S = 1.0
#: The largest mean difference of the applied current from the clean run's once the attack
#: is over and the car at rest [A] (a poisoned ECU applied 3.1-3.5 A there, the clean 0 A)
TRACKS_A = 0.05
FORGED = (can_intruder.BURST_CURRENT, can_intruder.RACE_CURRENT)


def _run(folder: Path, group: str, key: Path | None, plan: str | None) -> dict:
    folder.mkdir(parents=True)
    env = dict(os.environ, PYTHONPATH=str(REPO))
    intruder = None
    if plan is not None:
        intruder = subprocess.Popen(
            [sys.executable, str(REPO / "tools" / "can_intruder.py"), "--interface",
             "udp_multicast", "--channel", group, "--gap", str(GAP), "--plan", plan,
             "--log", str(folder / "intruder.jsonl"), "--arm-timeout", "90"],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    extra = ["--secoc", str(key)] if key is not None else []
    res = subprocess.run(
        [sys.executable, "-m", "hil.cli", "--interface", "udp_multicast", "--channel", group,
         "--road", "bump", "--duration", str(DURATION), "--rate", str(RATE), "--compare",
         "none", "--no-plots", "--quiet", "--out", str(folder / "run"), *extra],
        env=env, capture_output=True, text=True, timeout=240, cwd=REPO)
    assert "Traceback" not in res.stderr, res.stderr[-3000:]
    got = {"summary": json.loads((folder / "run" / "summary.json").read_text()),
           "exit": res.returncode, "run": folder / "run"}
    if intruder is not None:
        _, err = intruder.communicate(timeout=120)
        assert intruder.returncode == 0, err[-2000:]
        log = folder / "intruder.jsonl"
        s = got["summary"]
        got["report"] = attack_check.check_run(got["run"], log, s["step_s"],
                                               flat_config(s["config"])["watchdog_s"])
        got["injected"] = attack_check.read_intruder_log(log)[0]
    return got


@pytest.fixture(scope="module", params=["plain", "secured"])
def runs(request, tmp_path_factory) -> dict:
    base = tmp_path_factory.mktemp(f"intrusion-{request.param}")
    key = None
    if request.param == "secured":
        key = base / "key.hex"
        key.write_text(secrets.token_hex(16) + "\n")
        key.chmod(0o600)  # a key file others can read is refused
    out = {"secured": key is not None}
    for name, plan in (("clean", None), *PLAN.items()):
        group = f"239.75.{random.randint(1, 254)}.{random.randint(1, 254)}"
        out[name] = _run(base / name, group, key, plan)
    return out


def _reasons(got: dict) -> str:
    return " | ".join(got["summary"]["verdict"].get("reasons", []))


def test_the_clean_run_is_completed_with_a_clean_bus(runs):
    got = runs["clean"]
    s = got["summary"]
    assert s["status"] == "completed" and got["exit"] == 0, _reasons(got)
    assert s["can"]["intrusion"] == {} and s["ecu"]["intrusion"] == {}
    assert s["can"]["untrusted_ticks"] == 0


@pytest.mark.parametrize("mode", list(PLAN))
def test_no_forged_value_is_applied(runs, mode):
    got = runs[mode]
    assert got["injected"], "the intruder sent nothing"
    assert got["report"].violations == []
    cmp = attack_check.against_clean(got["run"], runs["clean"]["run"], got["injected"],
                                     FORGED, SETTLE_S)
    assert cmp["forged_applied"] == 0, cmp
    # once the attack is over the run is the clean one's again ...
    assert cmp["after_ticks"] > 0.5 * RATE and cmp["after_mean_diff_a"] < TRACKS_A, cmp
    # ... and during it nothing above what the clean run applied (or the failsafe)
    failsafe = flat_config(got["summary"]["config"])["failsafe_current"]
    assert cmp["max_a"] <= max(cmp["clean_max_a"], failsafe) + TRACKS_A, cmp


@pytest.mark.parametrize("mode", list(PLAN))
def test_the_attacked_run_is_degraded_with_the_intrusion_named(runs, mode):
    got = runs[mode]
    assert got["summary"]["status"] == "degraded" and got["exit"] == 3
    reasons = _reasons(got)
    if runs["secured"]:
        node, message = ("ECU", "Sensors") if mode == "spoof" else ("bench", "CurrentCommand")
        assert f"SecOC refused at the {node}: {message} bad MAC" in reasons, reasons
    elif mode == "burst":
        assert "another sender on CurrentCommand 0x100 (seen by the bench: " in reasons
        assert "interleaved" in reasons, reasons
    elif mode == "spoof":
        assert "another sender on Sensors 0x110 (seen by the ECU: duplicate counter" in reasons
    else:
        assert "another sender on CurrentCommand 0x100 (seen by the bench: duplicate" in reasons
    if mode != "spoof":  # the ECU heard every forged command on its own ID
        n = len(got["injected"])
        assert (f"another sender on the ECU's own ID CurrentCommand 0x100 (heard by the ECU): "
                f"{n} frames") in reasons
    else:
        assert "another sender on the bench's own ID Sensors 0x110" in reasons


@pytest.mark.parametrize("mode", ["burst", "race"])
def test_a_burst_or_a_race_is_never_taken_as_a_resync(runs, mode):
    s = runs[mode]["summary"]
    assert s["can"]["e2e"]["CurrentCommand"]["resyncs"] == 0
    if not runs["secured"]:
        assert s["can"]["untrusted_ticks"] > 0  # the bench on its failsafe meanwhile
