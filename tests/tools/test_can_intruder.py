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
