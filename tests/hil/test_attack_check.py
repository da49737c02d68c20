"""tools/attack_check.py finds a forged value applied to the plant (and only then), on a run
folder written by the bench's own writers."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from can_protocol import FrameCodec
from hil.loop.tick import channel_layout
from hil.record.channels import ChannelRecorder
from hil.record.trace import TraceRecorder

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))
import attack_check  # noqa: E402

H = 0.001
T0 = 1_800_000_000.0


def _write_run(folder: Path, applied: list[tuple[float, float, float]], forged_value: float):
    """A 30-tick run: one handshake Sensors frame, then one per tick, each answered by the ECU
    with current 0.01 * (index + 1) A; at tick 12 an intruder's command of ``forged_value``
    A; ``applied[k]`` = (current, c_demand, failsafe) of tick k."""
    codec, ecu = FrameCodec(), FrameCodec()
    trace = TraceRecorder(folder, "vcan0")
    injected = []
    for i in range(31):  # i = 0: the handshake; i = k + 1: the Sensors of tick k
        t = T0 + i * H
        sensors = codec.encode("Sensors", {"body_acc": 0.01 * i, "wheel_acc": 0.0,
                                           "susp_defl": 0.0}, timestamp=t)
        trace.write(sensors, rx=False)
        answer = ecu.encode("CurrentCommand", {
            "current": 0.01 * (i + 1), "c_demand": 2000.0, "sensor_counter": codec.counter_of(
                sensors), "sensor_crc": codec.crc_of(sensors), "ecu_state": 0,
            "sensors_ideal": 0}, timestamp=t + 2e-4)
        trace.write(answer, rx=True)
        if i == 12:
            forged = ecu.encode("CurrentCommand", {
                "current": forged_value, "c_demand": 2000.0, "sensor_counter": 0,
                "sensor_crc": 0, "ecu_state": 0, "sensors_ideal": 0}, timestamp=t + 5e-4)
            trace.write(forged, rx=True)
            injected.append({"t": t + 4e-4, "kind": "bad_crc", "to": "bench", "id": "100",
                             "data": bytes(forged.data).hex(), "fd": False})
    trace.close()
    names, units = channel_layout()
    rec = ChannelRecorder(folder, names, units, len(applied))
    for k, (current, c_demand, failsafe) in enumerate(applied):
        row = dict.fromkeys(names, 0.0)
        row.update(t=(k + 1) * H, current=current, c_demand=c_demand, failsafe=failsafe)
        rec.record([row[n] for n in names])
    rec.close()
    log = folder / "intruder.jsonl"
    log.write_text("".join(json.dumps(e) + "\n" for e in injected)
                   + json.dumps({"summary": {"bad_crc": 1}}) + "\n")
    return log


def _genuine(k: int) -> tuple[float, float, float]:
    """What tick k applies in a clean run: the answer to the previous Sensors frame."""
    return (round(0.01 * (k + 1), 4), 2000.0, 0.0)


def test_a_clean_run_has_no_violation(tmp_path: Path) -> None:
    applied = [_genuine(k) for k in range(30)]
    applied[20] = (1.0, 1600.0, 1.0)  # a failsafe tick is always allowed
    applied[21] = applied[19]  # a hold of an earlier answer, within the watchdog
    log = _write_run(tmp_path, applied, forged_value=1.2345)
    report = attack_check.check_run(tmp_path, log, H, 0.020)
    assert report.violations == []
    assert (report.ticks, report.forged_received, report.genuine_commands) == (30, 1, 31)
    assert report.failsafe_ticks == 1 and report.answers_to_unknown_sensors == 0


@pytest.mark.parametrize("tick, value, why", [
    (13, (1.2345, 2000.0, 0.0), "the intruder's value"),
    (14, (0.17, 2000.0, 0.0), "an answer to a Sensors frame not sent yet"),
    (29, (0.02, 2000.0, 0.0), "a hold longer than the watchdog (a replay)"),
    (5, (0.06, 1999.0, 0.0), "a damping no answer carried"),
])
def test_a_forged_value_applied_is_found(tmp_path: Path, tick: int, value: tuple,
                                         why: str) -> None:
    applied = [_genuine(k) for k in range(30)]
    applied[tick] = value
    log = _write_run(tmp_path, applied, forged_value=1.2345)
    report = attack_check.check_run(tmp_path, log, H, 0.010)
    assert [v[0] for v in report.violations] == [tick], why
