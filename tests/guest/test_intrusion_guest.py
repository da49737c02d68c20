"""A second sender on real SocketCAN: vcan0 (CAN FD MTU) in a Linux guest, one boot for four
runs: a clean run and an attacked one, SecOC off and on. The intruder (tools/can_intruder.py)
plays the burst (three commands with the counter 8 ahead), the spoof (Sensors with the
bench's next counter, plausible but extreme) and the race (a command answering the newest
Sensors frame before the ECU does) one after the other, with time to recover between them.

As on the host (tests/hil/test_intrusion_attack.py): no forged value beyond the failsafe is
applied, the applied current is the clean run's again once the attack is over, the attacked
run is ``degraded`` with each intrusion named and the node that saw it, the clean run is
``completed``. The guest's Python is about 20 times slower: 100 Hz, a 200 ms watchdog, the
intruder 40 ms between frames, no SCHED_FIFO (tests/guest/test_bus_attack_guest.py says
why)."""

from __future__ import annotations

import json
import secrets
import shlex
import sys
from pathlib import Path

import pytest
from qemu_guest import REPO_ROOT, project_command

from hil.config import flat_config

sys.path.insert(0, str(REPO_ROOT / "tools"))
import attack_check  # noqa: E402
import can_intruder  # noqa: E402

pytestmark = pytest.mark.guest

RATE = 100.0
DURATION = 12.0  # s: the plan ends about 6.6 s after the first command; the rest recovery
GAP = 0.04
#: the intruder arms at the first command, 1 s of standstill (and a slow guest) before tick 0
PLAN = "burst:50:15,spoof:100:15,race:150:15"
SETTLE_S = 1.5  # trust back after 32 ticks (0.32 s at 100 Hz), the car at rest again
TRACKS_A = 0.05
FORGED = (can_intruder.BURST_CURRENT, can_intruder.RACE_CURRENT)
RUNS = ("clean", "attacked", "clean-secured", "attacked-secured")


def _payload(python: str) -> str:
    """Four runs; for the attacked ones the intruder started (and listening) first."""
    q = shlex.quote
    hil = " ".join(q(a) for a in project_command("hil-run", python=python))
    intruder = [python, str(REPO_ROOT / "tools" / "can_intruder.py"), "--interface",
                "socketcan", "--channel", "vcan0", "--gap", str(GAP), "--plan", PLAN,
                "--arm-timeout", "400"]
    run = ["--interface", "socketcan", "--channel", "vcan0", "--rate", f"{RATE:g}",
           "--duration", f"{DURATION:g}", "--watchdog-ms", "200", "--ecu-start-timeout", "400",
           "--road", "bump", "--compare", "none", "--no-plots", "--quiet", "--no-rt-setup"]
    lines = ["#!/bin/sh", f"export PYTHONPATH={q(str(REPO_ROOT))}",
             f"export PATH={q(str(Path(python).parent))}:$PATH",
             "nrx() { cat /proc/net/can/rcvlist_* 2>/dev/null | grep -c ' vcan0 '; }"]
    for name in RUNS:
        extra = " --secoc /run/out/key.hex" if name.endswith("secured") else ""
        lines.append(f"mkdir -p /run/out/{name}")
        if name.startswith("attacked"):
            lines += [
                "N0=$(nrx)",
                " ".join(q(a) for a in intruder) + f" --log /run/out/{name}/intruder.jsonl"
                f" > /run/out/{name}/intruder.out 2>&1 &",
                "INTR=$!",
                'n=0; while [ "$(nrx)" -le "$N0" ] && [ $n -lt 1500 ]; do sleep 0.2; '
                "n=$((n + 1)); done"]
        lines += [f"{hil} {' '.join(run)} --out /run/out/{name}/run{extra}"
                  f" > /run/out/{name}/hil.out 2>&1",
                  f"echo $? > /run/out/{name}/hil.status"]
        if name.startswith("attacked"):
            lines.append(f"wait $INTR; echo $? > /run/out/{name}/intruder.status")
    lines.append("exit 0")
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def guest_runs(guest_script_once) -> dict:
    import plant_fmu

    plant_fmu.fmu_path("quarter_car", 2)  # built on the host: the guest's root is read-only
    key = f"(umask 077; echo {secrets.token_hex(16)} > /run/out/key.hex)"  # private: 0600
    script = _payload(sys.executable).replace("#!/bin/sh\n", f"#!/bin/sh\n{key}\n", 1)
    result = guest_script_once(script, timeout_s=1500).check()
    out = {}
    for name in RUNS:
        folder = result.out_dir / name
        hil_out = (folder / "hil.out").read_text()
        assert "Traceback" not in hil_out, hil_out[-3000:]
        got = {"summary": json.loads((folder / "run" / "summary.json").read_text()),
               "exit": int((folder / "hil.status").read_text()), "run": folder / "run"}
        if name.startswith("attacked"):
            assert (folder / "intruder.status").read_text().strip() == "0", (
                (folder / "intruder.out").read_text()[-2000:])
            s, log = got["summary"], folder / "intruder.jsonl"
            got["report"] = attack_check.check_run(got["run"], log, s["step_s"],
                                                   flat_config(s["config"])["watchdog_s"])
            got["injected"] = attack_check.read_intruder_log(log)[0]
        out[name] = got
    return out


def _reasons(got: dict) -> str:
    return " | ".join(got["summary"]["verdict"].get("reasons", []))


@pytest.mark.parametrize("name", ["clean", "clean-secured"])
def test_a_clean_run_on_vcan0_is_completed_with_a_clean_bus(guest_runs, name):
    got = guest_runs[name]
    s = got["summary"]
    assert s["can"]["interface"] == "socketcan" and s["can"]["channel"] == "vcan0"
    assert s["can"]["intrusion"] == {} and s["ecu"]["intrusion"] == {}, _reasons(got)
    assert s["status"] == "completed" and got["exit"] == 0, _reasons(got)


@pytest.mark.parametrize("secured", [False, True])
def test_no_forged_value_is_applied_on_vcan0(guest_runs, secured):
    suffix = "-secured" if secured else ""
    got, clean = guest_runs["attacked" + suffix], guest_runs["clean" + suffix]
    kinds = {e["kind"] for e in got["injected"]}
    assert kinds == {"burst", "spoof", "race"}, kinds
    assert got["report"].violations == []
    cmp = attack_check.against_clean(got["run"], clean["run"], got["injected"], FORGED,
                                     SETTLE_S)
    assert cmp["forged_applied"] == 0, cmp
    assert cmp["after_ticks"] > RATE and cmp["after_mean_diff_a"] < TRACKS_A, cmp
    failsafe = flat_config(got["summary"]["config"])["failsafe_current"]
    assert cmp["max_a"] <= max(cmp["clean_max_a"], failsafe) + TRACKS_A, cmp


@pytest.mark.parametrize("secured", [False, True])
def test_the_attacked_run_on_vcan0_names_each_intrusion(guest_runs, secured):
    got = guest_runs["attacked-secured" if secured else "attacked"]
    assert got["summary"]["status"] == "degraded" and got["exit"] == 3
    reasons = _reasons(got)
    assert "another sender on the ECU's own ID CurrentCommand 0x100 (heard by the ECU)" in reasons
    assert "another sender on the bench's own ID Sensors 0x110 (heard by the bench)" in reasons
    if secured:
        assert "SecOC refused at the bench: CurrentCommand bad MAC" in reasons, reasons
        assert "SecOC refused at the ECU: Sensors bad MAC" in reasons, reasons
    else:
        assert "another sender on CurrentCommand 0x100 (seen by the bench: " in reasons
        assert "interleaved" in reasons, reasons
        assert "another sender on Sensors 0x110 (seen by the ECU: duplicate counter" in reasons
    assert got["summary"]["can"]["e2e"]["CurrentCommand"]["resyncs"] == 0
