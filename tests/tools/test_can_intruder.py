"""The intruder's forgeries are built from the newest genuine counter the bus has carried,
however far behind its reading is and however long the genuine traffic paused (in-process
``virtual`` bus: a unit test of the tool the attack tests rely on)."""

from __future__ import annotations

import json
import random
import sys
import time
from pathlib import Path

import can
import pytest

from can_protocol import FrameCodec
from ecu.plausibility import SensorLimits

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tools"))
import can_intruder  # noqa: E402

CODEC = FrameCodec()


def _genuine_command(counter: int) -> can.Message:
    payload = CODEC.encode_payload(
        "CurrentCommand", {"current": 0.5, "c_demand": 3500.0, "ecu_state": 1, "sensors_ideal": 0,
                           "sensor_counter": 0, "sensor_crc": 0}, counter, strict=False)
    return can.Message(arbitration_id=CODEC.frame_id("CurrentCommand"), data=payload,
                       is_extended_id=False)


@pytest.fixture
def buses(tmp_path):
    channel = f"intruder-{random.random()}"
    ecu = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    wire = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    intruder = can_intruder.Intruder(wire, tmp_path / "log.jsonl", 0.005, 10,
                                     random.Random(1))
    yield ecu, intruder, tmp_path / "log.jsonl"  # the test closes the intruder
    ecu.shutdown()
    wire.shutdown()


def _forged_counters(log: Path, kind: str) -> list[int]:
    lines = [json.loads(ln) for ln in log.read_text().splitlines()]
    return [CODEC.counter_of(can.Message(arbitration_id=CODEC.frame_id("CurrentCommand"),
                                         data=bytes.fromhex(e["data"]),
                                         is_extended_id=False))
            for e in lines if e.get("kind") == kind]


def test_a_backlog_is_read_before_the_counter_jump(buses):
    ecu, intruder, log = buses
    for counter in range(7):  # 7 genuine commands wait unread
        ecu.send(_genuine_command(counter))
    intruder.inject("counter_jump")
    intruder.close()
    # 8 ahead of the newest (6), not of the oldest unread one (0): 0 + 8 would be 2 behind
    # the bench's last counter, 6 + 8 is 8 away from it, out of sequence either way round
    assert _forged_counters(log, "counter_jump") == [(6 + 8) % 16]


def test_a_pause_of_the_genuine_traffic_does_not_move_the_counter_on(buses):
    ecu, intruder, log = buses
    for counter in range(3):
        ecu.send(_genuine_command(counter))
        time.sleep(0.002)
    intruder.catch_up()
    time.sleep(0.3)  # the bench stopped sending: no command for 150 of those periods
    intruder.inject("overcurrent")
    intruder.close()
    assert _forged_counters(log, "overcurrent") == [4, 5, 6]  # 2, 3, 4 ahead of counter 2


def test_catching_up_ends_on_a_bus_that_never_goes_quiet(tmp_path):
    """An emulated intruder reads only as fast as the bus carries: every read finds one
    more frame waiting. Catching up reads what came before it began, and stops."""
    channel = f"busy-{random.random()}"
    ecu = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    wire = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    for counter in range(5):
        ecu.send(_genuine_command(counter))
    time.sleep(0.01)
    counter = iter(range(5, 100_000))
    plain_recv = wire.recv

    def recv_while_the_ecu_sends(timeout=None):
        ecu.send(_genuine_command(next(counter) % 16))
        return plain_recv(timeout)

    wire.recv = recv_while_the_ecu_sends
    intruder = can_intruder.Intruder(wire, tmp_path / "log.jsonl", 0.005, 10,
                                     random.Random(1))
    try:
        assert intruder.catch_up() == 6  # the 5 waiting, then the first newer one
        assert intruder.sniffed.command_counter == 5
    finally:
        intruder.close()
        ecu.shutdown()
        wire.shutdown()


def _sensors(counter: int) -> can.Message:
    return can.Message(arbitration_id=CODEC.frame_id("Sensors"), is_extended_id=False,
                       data=CODEC.encode_payload("Sensors", {"body_acc": 0.1, "wheel_acc": 1.0,
                                                             "susp_defl": 0.001}, counter))


def _forged(log: Path, kind: str) -> list[dict]:
    return [json.loads(ln) for ln in log.read_text().splitlines()
            if json.loads(ln).get("kind") == kind]


def test_a_burst_is_three_commands_ahead_of_the_newest_echoing_the_newest_sensors(buses):
    ecu, intruder, log = buses
    ecu.send(_sensors(4))
    for counter in range(3):
        ecu.send(_genuine_command(counter))
    intruder.inject("burst")
    intruder.close()
    assert _forged_counters(log, "burst") == [10, 11, 12]  # 8, 9, 10 ahead of 2
    for entry in _forged(log, "burst"):
        values = CODEC.decode_payload("CurrentCommand", bytes.fromhex(entry["data"]))
        assert values["current"] == pytest.approx(can_intruder.BURST_CURRENT)
        assert values["sensor_counter"] == 4
        assert values["sensor_crc"] == CODEC.crc_of(_sensors(4))


def test_a_spoof_takes_the_benchs_next_counter_with_plausible_values(buses):
    ecu, intruder, log = buses
    ecu.send(_sensors(6))
    intruder.inject("spoof")
    intruder.close()
    (entry,) = _forged(log, "spoof")
    frame = can.Message(arbitration_id=CODEC.frame_id("Sensors"), is_extended_id=False,
                        data=bytes.fromhex(entry["data"]))
    dec = FrameCodec().decode(frame)
    assert dec.status.usable and dec.counter == 7  # a valid CRC, the bench's next counter
    assert dec.values == pytest.approx(can_intruder.SPOOF_VALUES, abs=1e-4)
    assert SensorLimits().implausible(dec.values) == []


def test_a_race_answers_the_sensors_frame_it_heard_with_the_next_counter(buses):
    ecu, intruder, log = buses
    ecu.send(_genuine_command(9))
    intruder.catch_up()
    ecu.send(_sensors(3))
    intruder.inject("race")
    intruder.close()
    (entry,) = _forged(log, "race")
    values = CODEC.decode_payload("CurrentCommand", bytes.fromhex(entry["data"]))
    assert _forged_counters(log, "race") == [10]
    assert values["sensor_counter"] == 3 and values["current"] == pytest.approx(3.3333)
