"""The bench's link with a second sender on CurrentCommand (python-can's virtual bus: the
ECU played by the test): the burst that was taken as a resync, a duplicate counter, a
forged Sensors frame on the bench's own ID, SecOC refusals. While the conflict lasts the
bench applies its failsafe (not counted as the ECU's silence), its heartbeat carries the
untrusted-sender flag, and trust comes back after TRUST_AFTER clean commands."""

from __future__ import annotations

import time

import can
import pytest

from can_protocol import FrameCodec
from can_protocol.intrusion import TRUST_AFTER
from can_protocol.secoc import SecOc
from hil.ecu_link.bus_link import BusLink
from hil.ecu_link.command_checks import ReceptionPolicy
from hil.record.trace import TraceRecorder

OUTPUTS = {"body_acc": 0.5, "wheel_acc": -3.0, "susp_defl": 0.01}
FORGED = 2.7183  # A


@pytest.fixture
def rig():
    channel = f"second-sender-{time.monotonic_ns()}"
    bench = can.Bus(interface="virtual", channel=channel)
    ecu = can.Bus(interface="virtual", channel=channel)
    link = BusLink(bench, FrameCodec(), None, False, 1.0, 1600.0, watchdog_s=1.0,
                   policy=ReceptionPolicy(drain_s=1.0))
    yield link, ecu, FrameCodec()
    bench.shutdown()
    ecu.shutdown()


def _tick(link, ecu_bus, codec, k, current=2.0, extra=()):
    """Tick k: the bench sends Sensors, the genuine ECU answers, ``extra`` frames (made from
    the answer's values) follow; the command tick k applies (None: the failsafe)."""
    link.send(dict(OUTPUTS, body_acc=0.01 * k), k * 1e-3)
    sensors = None
    while (msg := ecu_bus.recv(0.01)) is not None:
        dec = codec.decode(msg)
        if dec.name == "Sensors":
            sensors = dec
    values = {"current": current, "c_demand": 3000.0, "sensor_counter": sensors.counter,
              "sensor_crc": sensors.crc, "ecu_state": 0, "sensors_ideal": 0}
    genuine = codec.encode("CurrentCommand", values)
    ecu_bus.send(genuine)
    for make in extra:
        frame = make(values, codec.counter_of(genuine))
        if frame is not None:
            ecu_bus.send(frame)
    cmd = link.command(k * 1e-3)
    return None if cmd.failsafe else round(cmd.current, 4)


def _forged(codec, values, counter):
    return can.Message(arbitration_id=0x100, is_extended_id=False, data=codec.encode_payload(
        "CurrentCommand", dict(values, current=FORGED), counter % 16))


def test_a_burst_in_its_own_sequence_gives_failsafe_until_trust_comes_back(rig):
    link, ecu, codec = rig
    assert [_tick(link, ecu, codec, k) for k in range(10)] == [2.0] * 10
    burst = [lambda v, c, i=i: _forged(codec, v, c + 8 + i) for i in range(3)]
    applied = [_tick(link, ecu, codec, 10, extra=burst)]
    applied += [_tick(link, ecu, codec, k) for k in range(11, 11 + TRUST_AFTER + 5)]
    assert FORGED not in applied
    # the burst came after tick 10's answer; tick 11's answer shows the genuine sequence
    # alive beside it: the failsafe from tick 11 on, the TRUST_AFTER-th clean answer after
    # it used again
    assert applied[0] == 2.0 and applied[1:TRUST_AFTER + 1] == [None] * TRUST_AFTER
    assert applied[TRUST_AFTER + 1:] == [2.0] * 5
    st = link.stats
    assert st.untrusted_ticks == TRUST_AFTER
    assert st.watchdog_trips == 0 and st.failsafe_ticks == 0  # the ECU was never silent
    report = link.watch.report()["CurrentCommand"]
    assert report["marks"]["interleaved"]["count"] == 3 and report["entries"] == 1
    rejected = link.rejections.as_dict()["by_message"]["CurrentCommand"]
    assert rejected == {"wrong_sequence": 3, "untrusted": TRUST_AFTER}
    assert link.codec.counters["CurrentCommand"]["resyncs"] == 0


def test_a_race_at_the_next_counter_is_a_duplicate(rig):
    link, ecu, codec = rig
    for k in range(5):
        _tick(link, ecu, codec, k)
    # the forged frame with the genuine one's counter, after it: refused, and seen
    applied = [_tick(link, ecu, codec, k, extra=[lambda v, c: _forged(codec, v, c)])
               for k in range(5, 45)]
    assert FORGED not in applied and set(applied) == {None}
    report = link.watch.report()["CurrentCommand"]
    assert report["marks"]["duplicate_counter"]["count"] == 40


def test_a_forged_sensors_frame_on_the_benchs_id_distrusts_the_answers(rig):
    link, ecu, codec = rig
    for k in range(5):
        _tick(link, ecu, codec, k)
    spoof = can.Message(arbitration_id=0x110, is_extended_id=False,
                        data=codec.encode_payload("Sensors", OUTPUTS, 3))
    applied = [_tick(link, ecu, codec, 5, extra=[lambda v, c: spoof])]
    applied += [_tick(link, ecu, codec, k) for k in range(6, 6 + TRUST_AFTER + 2)]
    assert applied[0] is None and applied[-2:] == [2.0, 2.0]
    assert link.watch.report()["Sensors"]["marks"]["own_id"]["count"] == 1
    assert link.stats.untrusted_ticks == TRUST_AFTER


def test_the_heartbeat_carries_the_untrusted_sender_flag(rig):
    link, ecu, codec = rig
    flags = []
    for k in range(4):
        extra = [lambda v, c: _forged(codec, v, c)] if k == 2 else []
        _tick(link, ecu, codec, k, extra=extra)
        _tick(link, ecu, codec, k)  # the duplicate is read by this tick
        link.send_status({"bench_state": 1, "sim_time": k * 1e-3, "overruns": 0,
                          "cmd_e2e_errors": 0})
        while (msg := ecu.recv(0.01)) is not None:
            dec = codec.decode(msg)
            if dec.name == "BenchStatus":
                flags.append(dec.values["untrusted_sender"])
    assert flags == [0, 0, 1, 1]


def test_secoc_refusals_are_named_and_the_authentic_answers_stay_trusted():
    channel = f"second-sender-secoc-{time.monotonic_ns()}"
    bench, ecu_bus = (can.Bus(interface="virtual", channel=channel) for _ in range(2))
    key = bytes(range(16))
    try:
        link = BusLink(bench, FrameCodec(), None, False, 1.0, 1600.0, watchdog_s=1.0,
                       policy=ReceptionPolicy(secoc=SecOc(key), drain_s=1.0))
        ecu, ecu_secoc, forger = FrameCodec(), SecOc(key), SecOc(bytes(16))
        applied = []
        for k in range(10):
            link.send(dict(OUTPUTS, body_acc=0.01 * k), k * 1e-3)
            sensors = None
            while (msg := ecu_bus.recv(0.01)) is not None:
                dec = ecu.decode(ecu_secoc.verify(msg).authentic)
                sensors = dec if dec.name == "Sensors" else sensors
            values = {"current": 2.0, "c_demand": 3000.0, "sensor_counter": sensors.counter,
                      "sensor_crc": sensors.crc, "ecu_state": 0, "sensors_ideal": 0}
            genuine = ecu.encode("CurrentCommand", values)
            ecu_bus.send(ecu_secoc.secure(genuine))
            ecu_bus.send(forger.secure(_forged(ecu, values, ecu.counter_of(genuine) + 1)))
            cmd = link.command(k * 1e-3)
            applied.append(None if cmd.failsafe else round(cmd.current, 4))
        assert applied == [2.0] * 10
        marks = link.watch.report()["CurrentCommand"]["marks"]
        assert marks["bad_mac"]["count"] == 10 and link.watch.trusted("CurrentCommand")
    finally:
        bench.shutdown()
        ecu_bus.shutdown()


def test_the_trace_keeps_each_frames_receive_time_in_time_order(tmp_path):
    """An EcuStatus that waited in the socket while the bench sent is written before the
    bench's later frame, with its own receive time (python-can's writer raised it to the
    frame before it: frames that waited all got one read time)."""
    channel = f"trace-order-{time.monotonic_ns()}"
    bench, ecu_bus = (can.Bus(interface="virtual", channel=channel) for _ in range(2))
    try:
        trace = TraceRecorder(tmp_path, "vcan0")
        link = BusLink(bench, FrameCodec(), trace, False, 1.0, 1600.0, watchdog_s=1.0,
                       policy=ReceptionPolicy(drain_s=1.0))
        ecu = FrameCodec()
        status = {"ecu_state": 0, "sensors_ideal": 0, "controller_id": 1, "fault_codes": 0,
                  "crc_errors": 0, "lost_frames": 0, "repeated_frames": 0,
                  "failsafe_entries": 0}
        for _ in range(3):
            ecu_bus.send(ecu.encode("EcuStatus", status))
            time.sleep(0.005)
        link.send_status({"bench_state": 0, "sim_time": 0.0, "overruns": 0,
                          "cmd_e2e_errors": 0})
        link.receive()  # reads the three, finds the socket empty
        assert trace.drain() == 4
        trace.close()
        lines = (tmp_path / "candump.log").read_text().splitlines()
        stamps = [float(ln.split()[0].strip("()")) for ln in lines]
        assert [ln.split()[2][:3] for ln in lines] == ["300", "300", "300", "310"]
        assert stamps == sorted(stamps) and len(set(stamps)) == 4
        assert stamps[1] - stamps[0] >= 0.004  # each its own receive time
    finally:
        bench.shutdown()
        ecu_bus.shutdown()


def test_a_frame_without_a_receive_time_gets_the_time_it_was_read():
    channel = f"no-stamp-{time.monotonic_ns()}"
    bench, ecu_bus = (can.Bus(interface="virtual", channel=channel) for _ in range(2))
    plain_recv = bench.recv

    def recv_unstamped(timeout=None):
        msg = plain_recv(timeout)
        if msg is not None:
            msg.timestamp = 0.0
        return msg

    bench.recv = recv_unstamped
    try:
        link = BusLink(bench, FrameCodec(), None, False, 1.0, 1600.0, watchdog_s=1.0,
                       policy=ReceptionPolicy(drain_s=1.0))
        ecu_bus.send(FrameCodec().encode("EcuStatus", {
            "ecu_state": 0, "sensors_ideal": 0, "controller_id": 1, "fault_codes": 0,
            "crc_errors": 0, "lost_frames": 0, "repeated_frames": 0, "failsafe_entries": 0}))
        before = time.time()
        msg = link._recv(0.1)
        assert before <= msg.timestamp <= time.time()
    finally:
        bench.shutdown()
        ecu_bus.shutdown()


def test_a_burst_after_a_gap_shorter_than_the_watchdog_is_no_restart():
    """At 100 Hz with a 200 ms watchdog (the guest's settings) the ECU's commands may pause
    for more than the DBC's 20 ms; a burst then is still no restart of the ECU."""
    channel = f"slow-{time.monotonic_ns()}"
    bench, ecu_bus = (can.Bus(interface="virtual", channel=channel) for _ in range(2))
    try:
        link = BusLink(bench, FrameCodec(), None, False, 1.0, 1600.0, watchdog_s=0.2,
                       policy=ReceptionPolicy(drain_s=1.0, cycle_s=0.01))
        codec = FrameCodec()
        last = {}
        for k in range(5):
            _tick(link, ecu_bus, codec, k, extra=[lambda v, c: last.update(v=v, c=c)])
        time.sleep(0.05)  # the ECU late by 5 cycles, then the burst before its next answer
        for i in range(3):
            ecu_bus.send(_forged(codec, last["v"], last["c"] + 8 + i))
        applied = [_tick(link, ecu_bus, codec, k) for k in range(5, 10)]
        assert FORGED not in applied
        assert link.codec.counters["CurrentCommand"]["resyncs"] == 0
        assert link.watch.report()["CurrentCommand"]["marks"]["interleaved"]["count"] == 3
    finally:
        bench.shutdown()
        ecu_bus.shutdown()
