"""The bench under attack on real SocketCAN: vcan0 (CAN FD MTU) in a Linux guest, one boot for
two runs, SecOC off and on, each with the intruder (tools/can_intruder.py) beside it and
can-utils' ``cangen`` for the flood.

In the guest Python runs about 20 times slower, so the run is 100 Hz with a 200 ms watchdog
(the default 20 ms trips constantly there, in clean runs too) and the intruder waits 40 ms
between its frames. The bench and its ECU run without SCHED_FIFO there: at their real-time
priorities, pinned one to each of the guest's two emulated CPUs and each using most of it, they
left the intruder, candump and the bus monitor without a CPU for seconds (2026-12-21: the
intruder stalled 3.3 s in one run and 12 s in another, its flood came after the run's last
tick); real time is measured on the host, not in an emulator. What must hold, as on the host
(tests/hil/test_bus_attack.py): every tick runs, the flood holds no tick longer than
``MAX_TICK_S``, nothing forged is ever applied, every forged frame is counted by kind; and what
only SocketCAN shows: the kernel filters keep the flood away from both nodes (only the bus
monitor hears it), candump's own record of the wire holds every forged frame, and the bench's
trace names ``vcan0`` for can-utils.
"""

from __future__ import annotations

import json
import secrets
import shlex
import subprocess
import sys
from collections import Counter
from pathlib import Path

import can
import numpy as np
import pytest
from qemu_guest import REPO_ROOT, project_command

from hil.record.channels import load_channels

sys.path.insert(0, str(REPO_ROOT / "tools"))
import attack_check  # noqa: E402

#: The guest's image, its boot and the attacked runs inside it (900 s allowed to the runs).
pytestmark = [pytest.mark.guest, pytest.mark.timeout(1800)]

RATE = 100.0
#: [s] The plan (the flood last) ends at ~4.6 s on a quick host and took 10.2 s after the
#: intruder armed on a slow one (2026-12-21: the flood then ended after the 8 s run's
#: last tick, leaving no recovery to judge); the rest is recovery.
DURATION = 14.0
GAP = 0.04
FLOOD = 20_000
MAX_TICK_S = 2.0  # emulated CPU: 20 times slower than the host's 0.1 s class
TO_BENCH = ("bad_crc", "counter_jump", "wrong_dlc", "overcurrent", "replay", "classic")


def _payload(python: str) -> str:
    """Two runs, each with the intruder started (and listening) first."""
    q = shlex.quote
    hil = " ".join(q(a) for a in project_command("hil-run", python=python))
    intruder = [python, str(REPO_ROOT / "tools" / "can_intruder.py"), "--interface",
                "socketcan", "--channel", "vcan0", "--gap", str(GAP), "--flood-cangen",
                "--flood-frames", str(FLOOD), "--flood-seconds", "2", "--arm-timeout", "400"]
    run = ["--interface", "socketcan", "--channel", "vcan0", "--rate", f"{RATE:g}",
           "--duration", f"{DURATION:g}", "--watchdog-ms", "200", "--ecu-start-timeout", "400",
           "--compare", "none", "--no-plots", "--quiet", "--no-rt-setup"]
    lines = ["#!/bin/sh", f"export PYTHONPATH={q(str(REPO_ROOT))}",
             f"export PATH={q(str(Path(python).parent))}:$PATH",
             "nrx() { cat /proc/net/can/rcvlist_* 2>/dev/null | grep -c ' vcan0 '; }"]
    for mode in ("plain", "secured"):
        extra = " --secoc /run/out/key.hex" if mode == "secured" else ""
        lines += [
            f"mkdir -p /run/out/{mode}",
            "N0=$(nrx)",
            " ".join(q(a) for a in intruder) + f" --log /run/out/{mode}/intruder.jsonl"
            f" > /run/out/{mode}/intruder.out 2>&1 &",
            "INTR=$!",
            'n=0; while [ "$(nrx)" -le "$N0" ] && [ $n -lt 1500 ]; do sleep 0.2; '
            "n=$((n + 1)); done",
            f"{hil} {' '.join(run)} --out /run/out/{mode}/run{extra}"
            f" > /run/out/{mode}/hil.out 2>&1",
            f"echo $? > /run/out/{mode}/hil.status",
            f"wait $INTR; echo $? > /run/out/{mode}/intruder.status",
        ]
    lines.append("exit 0")
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def guest_attack(guest_script_once) -> dict:
    import plant_fmu

    plant_fmu.fmu_path("quarter_car", 2)  # built on the host: the guest's root is read-only
    key = f"(umask 077; echo {secrets.token_hex(16)} > /run/out/key.hex)"  # private: 0600
    script = _payload(sys.executable).replace("#!/bin/sh\n", f"#!/bin/sh\n{key}\n", 1)
    result = guest_script_once(script, timeout_s=900).check()
    out = {"result": result}
    for mode in ("plain", "secured"):
        folder = result.out_dir / mode
        status = (folder / "hil.status").read_text().strip()
        hil_out = (folder / "hil.out").read_text()
        assert "Traceback" not in hil_out, hil_out[-3000:]
        assert (folder / "intruder.status").read_text().strip() == "0", (
            (folder / "intruder.out").read_text()[-2000:])
        summary = json.loads((folder / "run" / "summary.json").read_text())
        report = attack_check.check_run(folder / "run", folder / "intruder.jsonl",
                                        summary["step_s"], summary["config"]["ecu"]["watchdog_s"])
        out[mode] = {"summary": summary, "report": report, "status": status, "folder": folder,
                     "sent": attack_check.read_intruder_log(folder / "intruder.jsonl")[1][
                         "summary"]}
    return out


def _rejected(got: dict, node: str, message: str) -> dict:
    part = got["summary"]["can"] if node == "bench" else got["summary"]["ecu"]
    return part["rejected"]["by_message"].get(message, {})


@pytest.mark.parametrize("mode", ["plain", "secured"])
def test_period_kept_and_nothing_forged_applied_on_vcan0(guest_attack, mode):
    got = guest_attack[mode]
    s, report = got["summary"], got["report"]
    assert s["can"]["interface"] == "socketcan" and s["can"]["channel"] == "vcan0"
    assert s["realtime"]["ticks"] == round(RATE * DURATION) == report.ticks
    assert s["realtime"]["exec_us"]["max"] < MAX_TICK_S * 1e6
    assert report.violations == []
    drops = s["can"]["receive"]["socket_drops"]
    assert report.forged_received == sum(got["sent"][k] for k in TO_BENCH) > 0, drops
    # the kernel filters: neither node ever read a frame of the flood
    assert s["can"]["receive"]["kernel_filter"] and s["ecu"]["kernel_filter"]
    assert "0x555" not in s["can"]["rejected"]["foreign_ids"]
    assert "0x555" not in s["ecu"]["rejected"]["foreign_ids"]
    assert s["can"]["bus_monitor"]["foreign_ids"]["0x555"] > 0  # the listener heard it
    # the bench is back on the ECU's commands once the flood is over
    at = np.array(attack_check.tick_wall_times(got["folder"] / "run"))
    failsafe = load_channels(got["folder"] / "run")["failsafe"]
    _, end = attack_check.flood_window(got["folder"] / "intruder.jsonl")
    after = failsafe[at > end]
    assert after.size > 100 and after[-100:].mean() < 0.2


def test_every_forged_frame_counted_by_kind_on_vcan0(guest_attack):
    got = guest_attack["plain"]
    sent = got["sent"]
    cmd = _rejected(got, "bench", "CurrentCommand")
    assert cmd["wrong_crc"] == sent["bad_crc"] and cmd["wrong_length"] == sent["wrong_dlc"]
    assert cmd["wrong_sequence"] >= sent["counter_jump"]
    assert 1 <= cmd.get("implausible", 0) <= sent["overcurrent"]
    assert "stop_reason" not in got["summary"]  # the 6.5535 A never reached the plant
    # on SocketCAN the bench's own frames never come back: every Sensors frame it read is
    # someone else's
    assert _rejected(got, "bench", "Sensors") == {"own_id": sent["spoof_sensors"]}
    ecu_sensors = _rejected(got, "ecu", "Sensors")
    assert sum(ecu_sensors.values()) >= sent["spoof_sensors"] // 2
    assert _rejected(got, "ecu", "CurrentCommand") == {"own_id": sum(sent[k] for k in TO_BENCH)}


def test_with_secoc_nothing_forged_is_accepted_on_vcan0(guest_attack):
    got = guest_attack["secured"]
    sent, s = got["sent"], got["summary"]
    cmd = _rejected(got, "bench", "CurrentCommand")
    assert cmd["bad_mac"] == sent["bad_crc"] + sent["counter_jump"] + sent["overcurrent"]
    assert cmd["not_secured"] == sent["wrong_dlc"] + sent["classic"] > 0
    # a replay is never newer; genuine frames the slow guest read too late are untimely too
    assert cmd.get("replayed", 0) + cmd.get("untimely", 0) >= sent["replay"] > 0
    assert "wrong_crc" not in cmd and "implausible" not in cmd
    assert _rejected(got, "ecu", "Sensors").get("bad_mac") == sent["spoof_sensors"]
    assert got["report"].answers_to_unknown_sensors == 0
    assert s["can"]["bus_monitor"]["fd_frames"] > 0


def test_candump_saw_every_forged_frame_and_the_trace_plays_in_can_utils(guest_attack,
                                                                         tmp_path):
    wire = Counter((m.arbitration_id, bytes(m.data))
                   for m in guest_attack["result"].candump_frames())
    for mode in ("plain", "secured"):
        folder = guest_attack[mode]["folder"]
        injected = attack_check.read_intruder_log(folder / "intruder.jsonl")[0]
        forged = Counter((int(e["id"], 16), bytes.fromhex(e["data"])) for e in injected)
        assert not forged - wire, mode  # candump, the wire's own witness, has them all
        trace = folder / "run" / "candump.log"
        lines = trace.read_text().splitlines()
        assert {ln.split()[1] for ln in lines} == {"vcan0"}
        s = guest_attack[mode]["summary"]
        sensors = [ln.split()[-1] for ln in lines if " 110#" in ln]  # ours T, others' R
        assert sensors.count("T") == s["can"]["e2e"]["Sensors"]["tx"]
        assert sensors.count("R") == s["can"]["rejected"]["by_message"]["Sensors"]["own_id"]
        assert {ln.split()[-1] for ln in lines if " 100#" in ln} == {"R"}
        asc = tmp_path / f"{mode}.asc"
        done = subprocess.run(["log2asc", "-I", str(trace), "-O", str(asc), "vcan0"],
                              capture_output=True, text=True, timeout=60)
        assert done.returncode == 0, done.stderr
        assert asc.read_text().count("\n") > len(lines) // 2
        frames = list(can.LogReader(trace))
        assert len(frames) == len(lines)
