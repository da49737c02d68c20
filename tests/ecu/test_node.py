"""ECU node logic over python-can's in-process ``virtual`` bus, driven with a test clock."""

from __future__ import annotations

import statistics
import time
import uuid

import can
import pytest

from can_protocol import ECU_STATES, EcuFault, FrameCodec
from can_protocol.secoc import SecOc
from ecu.cli import _receive_spin, build_parser
from ecu.cli import main as ecu_main
from ecu.factory import build_core
from ecu.node import EcuNode, NodeConfig
from ecu.params import SuspensionParams
from ecu.timing import EcuTiming, receive_spin_s

P = SuspensionParams()
SAMPLE = {"body_acc": 0.8, "wheel_acc": -12.0, "susp_defl": 0.004}
TRUE_VEL = {"body_vel": 0.2, "wheel_vel": -0.1, "defl_vel": 0.3}


class Rig:
    """A node on one end of a virtual channel, the test (bench side) on the other."""

    def __init__(self, controller: str = "passive", **config: object) -> None:
        channel = f"ecu-test-{uuid.uuid4().hex}"
        self.node_bus = can.Bus(interface="virtual", channel=channel)
        self.bench_bus = can.Bus(interface="virtual", channel=channel)
        sensors = str(config.get("sensors", "estimated"))
        self.core = build_core(controller, sensors, with_mr_model=False)
        self.node = EcuNode(self.node_bus, FrameCodec(), self.core, NodeConfig(**config))
        self.bench = FrameCodec()  # the bench's own codec (encodes Sensors, decodes answers)

    def sensors(self, values: dict | None = None, **kw: object) -> can.Message:
        return self.bench.encode("Sensors", values or SAMPLE, **kw)

    def received(self) -> list:
        """Everything the node sent since the last call, decoded by the bench codec."""
        out = []
        while (msg := self.bench_bus.recv(timeout=0)) is not None:
            out.append(self.bench.decode(msg))
        return out

    def close(self) -> None:
        self.node_bus.shutdown()
        self.bench_bus.shutdown()


@pytest.fixture
def rig():
    rigs: list[Rig] = []

    def make(controller: str = "passive", **config: object) -> Rig:
        r = Rig(controller, **config)
        rigs.append(r)
        return r

    yield make
    for r in rigs:
        r.close()


def _commands(frames: list) -> list:
    return [f for f in frames if f.name == "CurrentCommand"]


def _status(frames: list) -> list:
    return [f for f in frames if f.name == "EcuStatus"]


def test_answers_each_sensor_frame_at_once_with_counter_echo(rig) -> None:
    r = rig("passive")
    for k in range(20):
        sent = r.sensors()
        answer = r.node.handle(sent, now=k * 0.001)
        assert answer is not None
        frames = _commands(r.received())
        assert len(frames) == 1
        cmd = frames[0]
        assert cmd.status.usable
        assert cmd.values["sensor_counter"] == k % 16
        assert cmd.values["c_demand"] == pytest.approx(P.c_passive, abs=0.05)
        assert cmd.values["current"] == 0.0  # ideal damper core: 0 A
        assert cmd.values["ecu_state"] == ECU_STATES["normal"]
    assert r.node.state == "normal" and r.node.commands_sent == 20


def test_commands_equal_the_offline_core(rig) -> None:
    # the node runs the same EcuCore as the offline mode: same inputs, same demands
    r = rig("skyhook")
    offline = build_core("skyhook", "estimated", with_mr_model=False)
    for k in range(200):
        values = {
            "body_acc": 2.0 * ((k % 37) / 37 - 0.5),
            "wheel_acc": -30.0 * ((k % 11) / 11 - 0.5),
            "susp_defl": 0.01 * ((k % 23) / 23 - 0.5),
        }
        r.node.handle(r.sensors(values), now=k * 0.001)
        quantized = r.node.codec.decode_payload(
            "Sensors", r.bench.encode_payload("Sensors", values, 0)
        )
        want = offline.step(quantized, 0.001).c_demand
        (cmd,) = _commands(r.received())
        assert cmd.values["c_demand"] == pytest.approx(want, abs=0.05 + 1e-9)


def test_bad_frames_not_answered_and_reported(rig) -> None:
    r = rig("passive", watchdog=1.0)
    r.node.poll(0.0)  # first status at t = 0 (startup)
    first = _status(r.received())
    assert first[0].values["ecu_state"] == ECU_STATES["startup"]
    good = r.sensors()
    assert r.node.handle(good, 0.001) is not None
    assert r.node.handle(good, 0.002) is None  # repeated counter
    bad = r.sensors()
    bad.data[4] ^= 0x01
    assert r.node.handle(bad, 0.003) is None  # wrong CRC
    r.bench.encode("Sensors", SAMPLE)  # one frame lost on the way
    assert r.node.handle(r.sensors(), 0.004) is not None  # gap: usable, answered
    r.received()
    r.node.poll(0.1)
    (status,) = _status(r.received())
    faults = EcuFault(status.values["fault_codes"])
    assert faults & EcuFault.CRC_ERROR and faults & EcuFault.REPEATED_FRAME
    assert faults & EcuFault.LOST_FRAMES and not faults & EcuFault.SENSOR_TIMEOUT
    assert status.values["crc_errors"] == 1 and status.values["repeated_frames"] == 1
    assert status.values["lost_frames"] == 2  # the corrupted one and the dropped one
    # latched bits clear after one status period
    r.node.handle(r.sensors(), 0.15)
    r.node.poll(0.2)
    (status,) = _status(r.received())
    assert status.values["fault_codes"] == 0


def test_watchdog_failsafe_and_recovery(rig) -> None:
    r = rig("passive", watchdog=0.020, failsafe_current=1.0, failsafe_period=0.010)
    # startup: no failsafe however long nothing comes
    for t in (0.0, 0.05, 0.5):
        r.node.poll(t)
    assert r.node.state == "startup" and not _commands(r.received())
    t_last = 1.0
    r.node.handle(r.sensors(), t_last)
    r.received()
    t = t_last
    while t < t_last + 0.0195:
        t += 0.0005
        r.node.poll(t)
    assert r.node.state == "normal" and not _commands(r.received())
    r.node.poll(t_last + 0.0205)
    assert r.node.state == "failsafe"
    (cmd,) = _commands(r.received())
    assert cmd.values["current"] == pytest.approx(1.0, abs=1e-4)
    assert cmd.values["ecu_state"] == ECU_STATES["failsafe"]
    assert cmd.values["c_demand"] == pytest.approx(P.c_passive, abs=0.05)
    # periodic: one command per failsafe period
    n = 0
    for j in range(1, 105):  # up to t_last + 0.1245: 10 more periods have begun
        r.node.poll(t_last + 0.0205 + j * 0.001)
        n += len(_commands(r.received()))
    assert n == 10
    r.node.poll(t_last + 1.0)  # status during failsafe
    status = _status(r.received())[-1]
    assert status.values["ecu_state"] == ECU_STATES["failsafe"]
    assert status.values["fault_codes"] & EcuFault.SENSOR_TIMEOUT
    assert status.values["failsafe_entries"] == 1
    # valid frames return: recovery at once, the estimator restarts
    answer = r.node.handle(r.sensors(), t_last + 1.001)
    assert answer is not None and r.node.state == "normal"
    (cmd,) = _commands(r.received())
    assert cmd.values["ecu_state"] == ECU_STATES["normal"]
    assert r.node.failsafe_entries == 1 and r.node.failsafe_exits == 1
    for j in range(2, 120):  # frames flow again every 1 ms
        r.node.handle(r.sensors(), t_last + 1.0 + j * 0.001)
        r.node.poll(t_last + 1.0 + j * 0.001)
    status = _status(r.received())[-1]
    assert status.values["ecu_state"] == ECU_STATES["normal"]
    assert not status.values["fault_codes"] & EcuFault.SENSOR_TIMEOUT
    assert r.node.summary()["e2e"]["stale"] == 1


def test_frames_read_late_but_come_in_time_keep_the_watchdog_quiet(rig) -> None:
    """Sensor frames that waited in the socket longer than the input age limit are refused as
    stale (their answers would come too late), but they came in time: the watchdog counts
    from their arrival, so a node that was held up itself does not enter failsafe once it has
    read them; the hold-up is counted. Frames that come after a silence longer than the
    watchdog time do not feed it."""
    r = rig("passive", watchdog=0.020, rate=1000.0)
    limit = r.node.config.max_input_age
    r.node.handle(r.sensors(), 1.0, waited_s=0.0001)
    r.node.poll(1.0)
    # the node held up 30 ms: it reads the frames of that time at 1.030, then decides
    waits = [0.030 - j * 0.001 + 0.0005 for j in range(1, 30)]
    for w in waits:
        r.node.handle(r.sensors(), 1.030, waited_s=w)
    r.node.poll(1.030)
    s = r.node.summary()
    assert r.node.state == "normal" and s["failsafe_entries"] == 0
    assert s["held_up"] == 1 and s["held_up_max_ms"] == pytest.approx(29.5)
    stale = s["rejected"]["by_message"]["Sensors"]["stale_input"]
    assert stale == sum(1 for w in waits if w > limit) > 0
    # the refused frames stayed in the E2E sequence: the newest ones follow without a gap
    assert (s["e2e"]["lost_frames"], s["e2e"]["wrong_sequence"]) == (0, 0)
    # the newest frames were fresh enough to answer: the watchdog runs from their use
    r.node.poll(1.0499)
    assert r.node.state == "normal"
    r.node.poll(1.0501)
    assert r.node.state == "failsafe" and r.node.failsafe_entries == 1
    # a frame that came 10 ms after that is the sensors' return after a silence: read late,
    # it is refused as stale and does not end failsafe; the entry is the sensors'
    r.node.handle(r.sensors(), 1.070, waited_s=0.010)
    r.node.poll(1.070)
    s = r.node.summary()
    assert r.node.state == "failsafe" and s["held_up"] == 2
    assert s["failsafe_entries_held_up"] == 0
    r.node.handle(r.sensors(), 1.071, waited_s=0.0001)
    assert r.node.state == "normal" and r.node.failsafe_exits == 1


def test_an_entry_decided_before_the_late_frames_were_read_is_the_nodes(rig) -> None:
    """When the watchdog decides before the node reads a frame that came in time (the loop
    reads at most ``_READ_BEFORE_WATCHDOG`` frames first), the frame read next explains the
    entry: counted as held up. A silence of the sensors is not."""
    r = rig("passive", watchdog=0.020, rate=1000.0)
    r.node.handle(r.sensors(), 1.0, waited_s=0.0001)
    r.node.poll(1.0 + 0.0201)
    assert r.node.state == "failsafe"
    r.node.handle(r.sensors(), 1.0302, waited_s=0.015)  # it came at 1.0152: in time
    r.node.handle(r.sensors(), 1.0302, waited_s=0.0001)
    s = r.node.summary()
    assert r.node.state == "normal"
    assert s["failsafe_entries"] == 1 and s["failsafe_entries_held_up"] == 1
    # the sensors silent 70 ms, then their first frame read 12 ms late: the entry is theirs
    r.node.poll(1.0302 + 0.021)
    assert r.node.state == "failsafe"
    r.node.handle(r.sensors(), 1.112, waited_s=0.012)
    r.node.handle(r.sensors(), 1.112, waited_s=0.0001)
    s = r.node.summary()
    assert s["failsafe_entries"] == 2 and s["failsafe_entries_held_up"] == 1
    assert r.node.state == "normal"


def test_the_loop_reads_what_waits_in_the_socket_before_the_watchdog_decides() -> None:
    """``EcuNode.run`` on a test clock: the node comes back 30 ms after its last frame with
    the frames of those 30 ms waiting in its socket (their receive timestamps say when they
    came). It reads them before its watchdog decides: no failsafe entry, one hold-up."""
    channel = f"ecu-test-{uuid.uuid4().hex}"
    node_bus = can.Bus(interface="virtual", channel=channel)
    bench_bus = can.Bus(interface="virtual", channel=channel, preserve_timestamps=True)
    clock = {"now": 1.0}
    wall0 = 1.0e9  # the wall clock of the frames' timestamps [s], 1.0 on the node's clock
    node = EcuNode(node_bus, FrameCodec(), build_core("passive", "estimated",
                                                      with_mr_model=False),
                   NodeConfig(watchdog=0.020, rate=1000.0, receive_spin=0.0),
                   clock=lambda: clock["now"],
                   wall_clock=lambda: wall0 + clock["now"] - 1.0)
    bench = FrameCodec()
    try:
        node.handle(bench.encode("Sensors", SAMPLE), 1.0, waited_s=0.0)
        node.poll(1.0)
        for j in range(1, 30):  # sent at 1.001 ... 1.029 while the node was held up
            msg = bench.encode("Sensors", SAMPLE)
            msg.timestamp = wall0 + j * 0.001
            bench_bus.send(msg)
        clock["now"] = 1.030
        calls = iter(range(40))
        node.run(lambda: next(calls) >= 35, max_wait=0.001)
        s = node.summary()
        assert node.state == "normal" and s["failsafe_entries"] == 0
        assert s["held_up"] == 1 and s["rejected"]["by_message"]["Sensors"]["stale_input"] > 0
        assert s["sensor_frames"] + s["rejected"]["by_message"]["Sensors"]["stale_input"] == 30
    finally:
        node_bus.shutdown()
        bench_bus.shutdown()


def _node_on_a_test_clock(times: list[float]) -> tuple[EcuNode, can.BusABC, FrameCodec]:
    """A node whose clock gives ``times`` one per call (then the last one), on a virtual
    bus; the other end and the bench's codec."""
    channel = f"ecu-test-{uuid.uuid4().hex}"
    node_bus = can.Bus(interface="virtual", channel=channel)
    bench_bus = can.Bus(interface="virtual", channel=channel)
    ticks = iter(times)
    last = [times[0]]

    def clock() -> float:
        last[0] = next(ticks, last[0])
        return last[0]

    node = EcuNode(node_bus, FrameCodec(), build_core("passive", "estimated",
                                                      with_mr_model=False),
                   NodeConfig(watchdog=0.020, rate=1000.0, receive_spin=0.0), clock=clock)
    return node, bench_bus, FrameCodec()


@pytest.mark.parametrize("woke_at, entries, not_run", [(1.046, 0, 1), (1.006, 1, 0)])
def test_the_watchdog_does_not_count_a_time_the_node_was_not_run(woke_at, entries,
                                                                 not_run) -> None:
    """``EcuNode.run`` on a test clock. Its wait (at most a quarter of the watchdog time)
    ends at 1.046 where it was due at 1.006: the node was not run for 40 ms (a pause of its
    CPU; the sensors' sender may have been paused as long), so the watchdog does not count
    them, and the silence it saw is 6 ms: no entry, one pause counted. A wait that ended on
    time at 1.006 and a check at 1.0205 is the sensors' silence: failsafe."""
    node, bench_bus, bench = _node_on_a_test_clock([1.001, woke_at, 1.0205])
    try:
        node.handle(bench.encode("Sensors", SAMPLE), 1.0, waited_s=0.0)
        node.poll(1.0)
        calls = iter(range(3))
        node.run(lambda: next(calls) >= 2, max_wait=0.05)  # two turns of its loop
        s = node.summary()
        assert s["failsafe_entries"] == entries and s["not_run"]["count"] == not_run
        if not_run:
            assert s["not_run"]["max_ms"] == pytest.approx(40.0)
            node.poll(1.0599)  # the watchdog runs on from 1.040: quiet for 20 ms more
            assert node.state == "normal"
            node.poll(1.0601)
            assert node.state == "failsafe"
    finally:
        node.bus.shutdown()
        bench_bus.shutdown()


def test_corrupted_frames_do_not_feed_the_watchdog(rig) -> None:
    r = rig("passive", watchdog=0.020)
    r.node.handle(r.sensors(), 0.0)
    for k in range(1, 40):
        bad = r.sensors()
        bad.data[2] ^= 0xFF
        r.node.handle(bad, k * 0.001)
        r.node.poll(k * 0.001)
    assert r.node.state == "failsafe"


def test_status_at_10_hz(rig) -> None:
    r = rig("mixed")
    for k in range(2000):  # 2 s at 1 kHz
        now = k * 0.001
        r.node.handle(r.sensors(), now)
        r.node.poll(now)
    status = _status(r.received())
    assert len(status) == 20
    assert all(s.status.usable for s in status)
    assert status[-1].values["controller_id"] == 8  # mixed
    assert status[-1].values["ecu_state"] == ECU_STATES["normal"]


def test_ignores_ids_it_does_not_consume(rig) -> None:
    r = rig("passive")
    own = FrameCodec()
    cmd = own.encode(
        "CurrentCommand",
        {"current": 1, "c_demand": 1, "sensor_counter": 0, "sensor_crc": 0, "ecu_state": 0,
         "sensors_ideal": 0},
    )
    status = r.node.codec.encode(
        "EcuStatus",
        dict.fromkeys(
            [
                "ecu_state",
                "sensors_ideal",
                "controller_id",
                "fault_codes",
                "crc_errors",
                "lost_frames",
                "repeated_frames",
                "failsafe_entries",
            ],
            0,
        ),
    )
    truevel = own.encode("SensorsTrueVel", TRUE_VEL)  # not consumed with estimated sensors
    for msg in (
        cmd,
        status,
        truevel,
        can.Message(arbitration_id=0x7AB, data=bytes(8), is_extended_id=False),
    ):
        assert r.node.handle(msg, 0.0) is None
    assert r.node.ignored == 4
    assert r.node.codec.counters["CurrentCommand"]["rx"] == 0
    assert r.node.codec.counters["unknown_id"]["rx"] == 1  # 0x7AB: not in the DBC
    assert not r.received()
    # someone else on the node's own IDs (the virtual bus never hands a node its own frames)
    rejected = r.node.summary()["rejected"]
    assert rejected["by_message"] == {"CurrentCommand": {"own_id": 1},
                                      "EcuStatus": {"own_id": 1}}
    assert rejected["foreign_ids"] == {"0x111": 1, "0x7AB": 1}
    assert r.node.fault_code() & EcuFault.UNTRUSTED_FRAME


def test_ideal_sensors_pair(rig) -> None:
    # on-off sky-hook with the true velocities: c_max when body_vel * defl_vel > 0
    r = rig("skyhook", sensors="ideal", rate=1000.0)
    assert r.node.handle(r.sensors(), 0.0) is None  # waits for the velocities
    answer = r.node.handle(r.bench.encode("SensorsTrueVel", TRUE_VEL), 0.0001)
    assert answer is not None
    (cmd,) = _commands(r.received())
    assert cmd.values["sensor_counter"] == 0 and cmd.values["sensors_ideal"] == 1
    assert cmd.values["c_demand"] == pytest.approx(P.c_max, abs=0.05)
    opposite = dict(TRUE_VEL, defl_vel=-0.3, wheel_vel=0.5)
    r.node.handle(r.sensors(), 0.001)
    r.node.handle(r.bench.encode("SensorsTrueVel", opposite), 0.0011)
    (cmd,) = _commands(r.received())
    assert cmd.values["c_demand"] == pytest.approx(P.c_min, abs=0.05)
    # the velocities do not come: answered after half a tick with the last ones, flagged
    r.node.handle(r.sensors(), 0.002)
    r.node.poll(0.0024)
    assert not _commands(r.received())
    r.node.poll(0.0026)
    (cmd,) = _commands(r.received())
    assert cmd.values["sensor_counter"] == 2
    assert r.node.fault_code() & EcuFault.TRUEVEL_MISSING


def test_turnaround_in_process(rig) -> None:
    r = rig("mixed")
    for k in range(2000):
        r.node.handle(r.sensors(), time.perf_counter())
        if k % 100 == 0:
            r.received()
    median_ms = statistics.median(r.node.turnaround) * 1e3
    assert r.node.summary()["turnaround_ms"]["median"] == pytest.approx(median_ms)
    assert median_ms < 0.2, f"median turnaround {median_ms:.3f} ms"


def test_summary_and_line(rig) -> None:
    r = rig("passive")
    for k in range(5):
        r.node.handle(r.sensors(), k * 0.001)
    r.node.shutdown()
    assert _status(r.received())
    s = r.node.summary()
    assert s["sensor_frames"] == 5 and s["commands"] == 5 and s["status_frames"] == 1
    assert s["counters"]["Sensors"]["ok"] == 5
    line = r.node.summary_line()
    assert "5 sensor frames" in line and "failsafe entries=0" in line and "\n" not in line


def test_config_validation() -> None:
    with pytest.raises(ValueError):
        NodeConfig(sensors="magic")
    with pytest.raises(ValueError):
        NodeConfig(watchdog=0.0)
    with pytest.raises(ValueError):
        NodeConfig(failsafe_current=-1.0)


def test_cli_one_line_error_for_unknown_controller(capsys: pytest.CaptureFixture[str]) -> None:
    from ecu.cli import main

    assert main(["--interface", "virtual", "--channel", "x", "--controller", "nope"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("ecu-run: error:") and "\n" not in err


def test_implausible_sensor_values_are_refused_counted_and_leave_the_sequence(rig) -> None:
    r = rig("passive", watchdog=1.0)
    assert r.node.handle(r.sensors(counter=0), 0.000) is not None
    for k, values in enumerate(({"body_acc": 0.0, "wheel_acc": 588.0, "susp_defl": 0.0},  # 60 g
                                {"body_acc": 60.0, "wheel_acc": 0.0, "susp_defl": 0.0},
                                {"body_acc": 0.0, "wheel_acc": 0.0, "susp_defl": 0.3})):
        assert r.node.handle(r.sensors(values, counter=1), 0.001 + k * 1e-4) is None
    assert r.node.fault_code() & EcuFault.IMPLAUSIBLE
    # the refused frames did not move the sequence on: the bench's own frame 1 is in order
    assert r.node.handle(r.sensors(counter=1), 0.002) is not None
    s = r.node.summary()
    assert s["rejected"]["by_message"] == {"Sensors": {"implausible": 3}}
    assert s["sensor_frames"] == 2 and s["sensor_frames_received"] == 5
    assert s["commands"] == 2


def test_a_counter_jump_is_refused_and_a_restarted_sender_followed_after_three(rig) -> None:
    r = rig("passive", watchdog=1.0)
    assert r.node.handle(r.sensors(counter=0), 0.000) is not None
    assert r.node.handle(r.sensors(counter=3), 0.001) is not None  # 2 lost: still in order
    assert r.node.handle(r.sensors(counter=12), 0.002) is None  # +9: a sequence error
    assert r.node.handle(r.sensors(counter=13), 0.003) is None
    # 3 in a row, but the old sequence is alive (its last frame 3 ms old, the watchdog 1 s):
    # no restart, a second sender; never followed
    assert r.node.handle(r.sensors(counter=14), 0.004) is None
    # the sender restarted after a silence longer than the watchdog: followed after three
    assert r.node.handle(r.sensors(counter=7), 1.100) is None
    assert r.node.handle(r.sensors(counter=8), 1.101) is None
    assert r.node.handle(r.sensors(counter=9), 1.102) is not None
    assert r.node.handle(r.sensors(counter=10), 1.103) is not None
    e2e = r.node.summary()["e2e"]
    assert e2e["wrong_sequence"] == 5 and e2e["lost_frames"] == 2


def test_a_secured_node_answers_only_authentic_frames_and_secures_its_answers() -> None:
    channel = f"ecu-secoc-{uuid.uuid4().hex}"
    node_bus = can.Bus(interface="virtual", channel=channel)
    bench_bus = can.Bus(interface="virtual", channel=channel)
    key = bytes(range(16))
    try:
        node = EcuNode(node_bus, FrameCodec(), build_core("passive", "estimated",
                                                          with_mr_model=False),
                       NodeConfig(watchdog=1.0), secoc=SecOc(key))
        bench, bench_secoc = FrameCodec(), SecOc(key)
        plain = bench.encode("Sensors", SAMPLE)
        assert node.handle(plain, 0.0) is None  # a correct CRC and counter, but no MAC
        wrong_key = SecOc(bytes(16)).secure(bench.encode("Sensors", SAMPLE, counter=0))
        assert node.handle(wrong_key, 0.001) is None
        good = bench_secoc.secure(bench.encode("Sensors", SAMPLE, counter=0))
        assert node.handle(good, 0.002) is not None
        answer = bench_bus.recv(0.1)
        verified = bench_secoc.verify(answer)
        assert answer.is_fd and verified.status == "authentic"
        cmd = bench.decode(verified.authentic)
        assert cmd.values["sensor_counter"] == 0 and cmd.values["sensor_crc"] == good.data[0]
        assert node.handle(good, 0.003) is None  # the same frame again
        s = node.summary()
        assert s["rejected"]["by_message"]["Sensors"] == {"not_secured": 1, "bad_mac": 1,
                                                          "replayed": 1}
        assert s["sensor_frames"] == 1 and s["secoc"]["authentic"] == 1
    finally:
        node_bus.shutdown()
        bench_bus.shutdown()


def test_cli_one_line_error_for_a_bad_key_file(tmp_path, capsys) -> None:
    from ecu.cli import main

    bad = tmp_path / "key.hex"
    bad.write_text("not a key\n")
    bad.chmod(0o600)
    assert main(["--interface", "virtual", "--channel", "x", "--secoc", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("ecu-run: error:") and "32 hex digits" in err and "\n" not in err


class _RecordingClock:
    """The node's clock [s] for the receive tests: a read costs 5 us, a wait its timeout."""

    def __init__(self, now: float) -> None:
        self.now = now

    def __call__(self) -> float:
        self.now += 5e-6
        return self.now


def _record_receives(node: EcuNode, clock: _RecordingClock, frame_at: float | None = None,
                     frame: can.Message | None = None) -> list[float]:
    """Make the node's bus record each receive timeout [s] and wait it out on ``clock``;
    it hands ``frame`` to the first receive at or after ``frame_at`` [s]."""
    timeouts: list[float] = []

    def recv(timeout: float | None = None) -> can.Message | None:
        timeouts.append(timeout)
        if frame_at is not None and clock.now >= frame_at:
            return frame
        clock.now += timeout or 0.0
        return None

    node.bus.recv = recv
    return timeouts


def test_an_event_driven_node_polls_around_the_next_sensors_frame(rig) -> None:
    """At 1 kHz the node waits blocked until 100 us before the next Sensors frame is due
    (one period after the last one came), polls without blocking until 100 us after, then
    blocks for the rest of its timeout: a frame that comes then need not wake it."""
    r = rig("passive", rate=1000.0)
    r.node.handle(r.sensors(), now=1.0, waited_s=0.0)
    clock = _RecordingClock(1.0)
    r.node.clock = clock
    timeouts = _record_receives(r.node, clock)
    assert r.node._next_frame(0.05, 1.0) is None
    assert timeouts[0] == pytest.approx(0.0009)
    polls = timeouts[1:-1]
    assert polls and set(polls) == {0.0}
    assert 1.0011 <= clock.now <= 1.0011 + 0.0001 + timeouts[-1]
    assert timeouts[-1] == pytest.approx(0.05 - 0.0011, abs=2e-5)


def test_a_frame_that_comes_while_polling_is_taken_at_once(rig) -> None:
    r = rig("passive", rate=1000.0)
    r.node.handle(r.sensors(), now=1.0, waited_s=0.0)
    clock = _RecordingClock(1.0)
    r.node.clock = clock
    frame = r.sensors()
    timeouts = _record_receives(r.node, clock, frame_at=1.00095, frame=frame)
    assert r.node._next_frame(0.05, 1.0) is frame
    assert timeouts[-1] == 0.0 and clock.now < 1.001


@pytest.mark.parametrize("config", [{"receive_spin": 0.0}, {"timing": EcuTiming(period=0.002)}])
def test_without_polling_the_node_blocks_for_its_whole_timeout(rig, config) -> None:
    """``receive_spin`` 0, or an ECU on its own clock: one blocking receive."""
    r = rig("passive", rate=1000.0, **config)
    r.node.handle(r.sensors(), now=1.0, waited_s=0.0)
    clock = _RecordingClock(1.0)
    r.node.clock = clock
    timeouts = _record_receives(r.node, clock)
    assert r.node._next_frame(0.05, 1.0) is None
    assert timeouts == [0.05]


def test_the_polling_span_is_a_share_of_the_period_and_at_most_100_us() -> None:
    assert receive_spin_s(1e-3) == pytest.approx(100e-6)
    assert receive_spin_s(1e-4) == pytest.approx(15e-6)
    with pytest.raises(ValueError, match="receive_spin"):
        NodeConfig(receive_spin=-1e-6)


def test_the_whole_wait_counts_as_waiting_so_that_a_signal_ends_it(rig) -> None:
    """ecu.cli's SIGTERM handler leaves a wait at once only while ``node.waiting``: it must
    hold in the blocking parts, in the polls and between them (where the node reads its
    clock), and be given back after."""
    r = rig("passive", rate=1000.0)
    r.node.handle(r.sensors(), now=1.0, waited_s=0.0)
    seen: list[bool] = []

    class Clock(_RecordingClock):
        def __call__(self) -> float:
            seen.append(r.node.waiting)
            return super().__call__()

    clock = Clock(1.0)
    r.node.clock = clock
    timeouts = _record_receives(r.node, clock)
    assert not r.node.waiting
    r.node._next_frame(0.05, 1.0)
    assert len(timeouts) > 3 and len(seen) > 3 and all(seen)
    assert not r.node.waiting


def test_ecu_run_polls_by_default_only_as_a_real_time_process() -> None:
    parse = build_parser().parse_args
    assert _receive_spin(parse([])) == 0.0
    assert _receive_spin(parse(["--realtime", "70"])) is None  # the node's own default
    assert _receive_spin(parse(["--receive-spin-us", "40"])) == pytest.approx(40e-6)


@pytest.mark.parametrize("value", ["-5", "nan"])
def test_ecu_run_refuses_a_negative_spin_in_one_line(value, capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        ecu_main(["--receive-spin-us", value, "-i", "virtual", "-c", "spin-test"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"ecu-run: error: --receive-spin-us must be >= 0 us (got {value}) "
                   "(see ecu-run --help)"]  # one line, no usage block
