"""The bench's CAN side: sample and hold, watchdog, waiting for the ECU on a late tick."""

import time

import can
import pytest

from can_protocol import FrameCodec
from hil.ecu_link.bus_link import BusLink

OUTPUTS = {"body_acc": 0.5, "wheel_acc": -2.0, "susp_defl": 0.01, "body_vel": 0.1,
           "wheel_vel": 0.2, "defl_vel": -0.1}


@pytest.fixture
def buses():
    channel = f"links-{time.monotonic_ns()}"
    bench = can.Bus(interface="virtual", channel=channel)
    ecu = can.Bus(interface="virtual", channel=channel)
    yield bench, ecu
    bench.shutdown()
    ecu.shutdown()


def _answer(ecu_bus, ecu_codec, current=2.0, c=3000.0):
    """Play the ECU: read the newest Sensors frame and answer it."""
    sensors = None
    while (msg := ecu_bus.recv(0.01)) is not None:
        dec = ecu_codec.decode(msg)
        if dec.name == "Sensors":
            sensors = dec
    ecu_bus.send(ecu_codec.encode("CurrentCommand", {
        "current": current, "c_demand": c, "sensor_counter": sensors.counter,
        "sensor_crc": sensors.crc, "ecu_state": 0, "sensors_ideal": 0}))


def test_commands_are_held_and_the_watchdog_trips_on_simulated_time(buses):
    bench_bus, ecu_bus = buses
    link = BusLink(bench_bus, FrameCodec(), None, False, failsafe_current=1.0,
                   failsafe_c=1600.0, watchdog_s=0.020)
    ecu_codec = FrameCodec()
    link.send(OUTPUTS, 0.0)
    _answer(ecu_bus, ecu_codec, current=2.5)
    assert link.command(0.001).current == pytest.approx(2.5, abs=1e-4)
    # no new command: held until 20 ms of simulated time have passed, then failsafe
    for k in range(2, 21):
        cmd = link.command(k * 0.001)
        assert not cmd.failsafe and cmd.current == pytest.approx(2.5, abs=1e-4)
    cmd = link.command(0.0225)
    assert cmd.failsafe and cmd.current == 1.0
    assert link.stats.failsafe_events == [(0.0225, "failsafe entered")]
    link.send(OUTPUTS, 0.023)
    _answer(ecu_bus, ecu_codec, current=0.5)
    cmd = link.command(0.024)
    assert not cmd.failsafe and cmd.current == pytest.approx(0.5, abs=1e-4)
    assert link.stats.failsafe_events[-1] == (0.024, "failsafe left")


def test_a_late_tick_waits_for_the_answer_but_not_for_a_dead_ecu(buses):
    bench_bus, ecu_bus = buses
    link = BusLink(bench_bus, FrameCodec(), None, False, 1.0, 1600.0)
    ecu_codec = FrameCodec()
    link.send(OUTPUTS, 0.0)
    _answer(ecu_bus, ecu_codec)
    assert link.wait_for_answer(0.5)
    link.send(OUTPUTS, 0.001)  # no answer this time
    t0 = time.monotonic()
    assert not link.wait_for_answer(0.05)
    assert time.monotonic() - t0 >= 0.05
    t0 = time.monotonic()
    assert not link.wait_for_answer(0.05)  # gave up: no second stall
    assert time.monotonic() - t0 < 0.01
    link.send(OUTPUTS, 0.002)
    _answer(ecu_bus, ecu_codec)
    assert link.wait_for_answer(0.5)  # answers again: waiting is back on
