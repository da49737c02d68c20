"""The bench's CAN side: sample and hold, watchdog, waiting for the ECU on a late tick."""

import time

import can
import pytest

from can_protocol import FrameCodec
from can_protocol.secoc import SecOc
from hil.ecu_link.bus_link import BusLink
from hil.ecu_link.command_checks import ReceptionPolicy, SensorHistory
from hil.record.trace import TraceRecorder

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


def test_a_late_tick_with_a_lag_of_one_waits_only_for_an_ecu_two_frames_behind(buses):
    """--catch-up-lag 1: the ECU answers frame k while the bench computes tick k + 1; a late
    tick waits only once the ECU falls two frames behind, and then for any answer that brings
    it back within one."""
    bench_bus, ecu_bus = buses
    link = BusLink(bench_bus, FrameCodec(), None, False, 1.0, 1600.0)
    ecu_codec = FrameCodec()
    link.send(OUTPUTS, 0.0)
    _answer(ecu_bus, ecu_codec)
    link.send(OUTPUTS, 0.001)  # one frame behind: no wait at all
    t0 = time.monotonic()
    assert link.wait_for_answer(0.05, lag=1)
    assert time.monotonic() - t0 < 0.01
    assert not link.wait_for_answer(0.05, lag=0)  # the strict wait still waits, and gives up
    sensors = _newest_sensors(ecu_bus, ecu_codec)  # the ECU reads frame 1 ...
    link.send(OUTPUTS, 0.002)  # ... the bench sends frame 2: two behind
    ecu_bus.send(_command(ecu_codec, sensors, counter=1))  # the answer to frame 1
    assert link.wait_for_answer(0.5, lag=1)  # one behind again
    assert link.command(0.003).current == pytest.approx(2.0, abs=1e-4)
    assert not link.wait_for_answer(0.05, lag=0)  # frame 2 itself is not answered


def test_a_late_answer_ends_the_giving_up(buses):
    """A bench that gave up waiting races ahead of the ECU; the first answer from it, even a
    late one, shows it alive and behind, and the next late tick waits for it again."""
    bench_bus, ecu_bus = buses
    link = BusLink(bench_bus, FrameCodec(), None, False, 1.0, 1600.0)
    ecu_codec = FrameCodec()
    link.send(OUTPUTS, 0.0)
    _answer(ecu_bus, ecu_codec)
    link.send(OUTPUTS, 0.001)
    sensors = _newest_sensors(ecu_bus, ecu_codec)  # the ECU read frame 1, then stalled
    assert not link.wait_for_answer(0.02)  # gave up
    for k in range(2, 11):  # the bench races on: frame 1 is now older than the window
        link.send(OUTPUTS, k * 0.001)
        assert not link.wait_for_answer(0.02)
    ecu_bus.send(_command(ecu_codec, sensors, counter=1))  # its answer to frame 1: late
    link.receive()
    assert link.rejections.total("CurrentCommand") == 1
    t0 = time.monotonic()
    assert not link.wait_for_answer(0.05)  # waits again (and gives up again: no answer)
    assert time.monotonic() - t0 >= 0.05


def _answered_link(buses, watchdog_s, current):
    """A bench link (no time limit on reading) whose first Sensors frame the ECU answered
    with ``current`` [A], held at the next tick; (link, the ECU's codec, that frame)."""
    bench_bus, ecu_bus = buses
    link = BusLink(bench_bus, FrameCodec(), None, False, 1.0, 1600.0, watchdog_s=watchdog_s,
                   policy=ReceptionPolicy(drain_s=1.0))
    ecu = FrameCodec()
    link.send(OUTPUTS, 0.0)
    first = _newest_sensors(ecu_bus, ecu)
    ecu_bus.send(_command(ecu, first, 0, current=current))
    assert _held_current(link, 0.001) == current
    return link, ecu, first


def test_late_answers_stay_in_the_e2e_sequence(buses):
    """Answers refused as late are the ECU's own, in sequence: the E2E state moves on with
    them, so the answer after fifteen of them (a counter delta of 16, 0 modulo 16) is neither
    a repeat nor out of sequence, and is taken."""
    _, ecu_bus = buses
    link, ecu, old = _answered_link(buses, 1.0, 1.5)  # answered in time: the sequence starts
    for k in range(1, 10):  # nine newer frames: an answer to the first now comes too late
        link.send(OUTPUTS, k * 1e-3)
    newest = _newest_sensors(ecu_bus, ecu)
    for counter in range(1, 16):
        ecu_bus.send(_command(ecu, old, counter, current=0.5))
    ecu_bus.send(_command(ecu, newest, 16, current=2.5))
    assert _held_current(link, 0.01) == 2.5
    assert link.rejections.as_dict()["by_message"]["CurrentCommand"] == {"late_answer": 15}
    e2e = link.codec.counters["CurrentCommand"]
    assert (e2e["lost_frames"], e2e["repeated"], e2e["wrong_sequence"]) == (0, 0, 0)


def test_the_ecus_failsafe_command_is_never_an_answer(buses):
    """The ECU's failsafe commands echo its last answered frame: to the bench that echo is an
    answer again (an ECU on its own clock). They stay in the E2E sequence and are counted, but
    the bench keeps holding the last real answer and its own watchdog decides on failsafe, so
    a failsafe value never reaches the plant as if it were a law's answer (failed CI once: the
    attack test found 1 A / 1600 N s/m applied at a tick not marked failsafe)."""
    _, ecu_bus = buses
    link, ecu, answered = _answered_link(buses, 0.020, 2.5)
    link.send(OUTPUTS, 0.001)  # the ECU stalls: it answers no newer frame
    for counter, echo in ((1, answered), (2, _newest_sensors(ecu_bus, ecu))):
        ecu_bus.send(_command(ecu, echo, counter, current=1.0, c=1600.0, ecu_state=1))
        assert _held_current(link, 0.002 + counter * 1e-3) == 2.5
    assert link.stats.ecu_failsafe_commands == 2 and link.stats.answers_repeated == 0
    e2e = link.codec.counters["CurrentCommand"]
    assert (e2e["lost_frames"], e2e["repeated"], e2e["wrong_sequence"]) == (0, 0, 0)
    assert link.command(0.0215).failsafe  # the bench's watchdog, 20 ms after the answer


def test_the_history_counts_the_frames_since_the_newest_answer():
    history = SensorHistory()
    assert history.behind == 0 and not history.awaiting  # nothing sent
    for counter in range(3):
        history.sent(counter, 0x100 + counter, time.time())
    assert history.behind == 3
    history.answer(1, 0x101)
    assert history.behind == 1 and history.awaiting
    history.answer(0, 0x100)  # an older answer later: the ECU is no further behind
    assert history.behind == 1
    history.stop_awaiting()  # the newest will get no answer (fault injection)
    assert history.behind == 0 and not history.awaiting


def _newest_sensors(ecu_bus, ecu_codec):
    sensors = None
    while (msg := ecu_bus.recv(0.01)) is not None:
        dec = ecu_codec.decode(msg)
        if dec.name == "Sensors":
            sensors = dec
    return sensors


def _command(ecu_codec, sensors, counter, current=2.0, c=3000.0, **kw):
    values = {"current": current, "c_demand": c, "sensor_counter": sensors.counter,
              "sensor_crc": sensors.crc, "ecu_state": 0, "sensors_ideal": 0}
    values.update(kw)
    return ecu_codec.encode("CurrentCommand", values, counter=counter, strict=False)


def _held_current(link, t):
    cmd = link.command(t)
    return None if cmd.failsafe else round(cmd.current, 4)


def test_forged_commands_are_refused_by_kind_and_never_held(buses, tmp_path):
    bench_bus, ecu_bus = buses
    trace = TraceRecorder(tmp_path, "vcan0")
    link = BusLink(bench_bus, FrameCodec(), trace, False, 1.0, 1600.0, watchdog_s=1.0,
                   policy=ReceptionPolicy(drain_s=1.0))  # a loaded machine: no time limit
    ecu = FrameCodec()
    link.send(OUTPUTS, 0.0)
    s0 = _newest_sensors(ecu_bus, ecu)
    ecu_bus.send(_command(ecu, s0, 0, current=2.5))
    assert _held_current(link, 0.001) == 2.5
    link.send(dict(OUTPUTS, body_acc=0.6), 0.001)
    s1 = _newest_sensors(ecu_bus, ecu)
    bad_crc = _command(ecu, s1, 1, current=1.1)
    bad_crc.data[0] ^= 0xFF
    for msg in (_command(ecu, s1, 1, current=6.5535),  # beyond I_max = 3.5 A
                _command(ecu, s1, 1, c=100.0),  # below c_min = 1200 N s/m
                _command(ecu, s1, 1, sensor_crc=(s1.crc + 1) % 256),  # answers no frame sent
                bad_crc,
                can.Message(arbitration_id=0x100, is_extended_id=False,
                            data=bytes(bad_crc.data[:5]))):
        ecu_bus.send(msg)
    assert _held_current(link, 0.002) == 2.5  # nothing forged was taken
    rejected = link.rejections.as_dict()["by_message"]["CurrentCommand"]
    assert rejected == {"implausible": 2, "echo_unknown": 1, "wrong_crc": 1,
                        "wrong_length": 1}
    # the genuine answer still comes through: refused frames did not move the sequence on
    ecu_bus.send(_command(ecu, s1, 1, current=0.7))
    assert _held_current(link, 0.003) == 0.7
    # a second answer to the same frame (an ECU on its own, faster clock) is taken, in
    # sequence; the same frame again (its counter repeated) is not (other data under a
    # repeated counter is a second sender: tests/hil/test_second_sender.py)
    ecu_bus.send(_command(ecu, s1, 2, current=0.9))
    assert _held_current(link, 0.004) == 0.9 and link.stats.answers_repeated == 1
    ecu_bus.send(_command(ecu, s1, 2, current=0.9))
    link.send(dict(OUTPUTS, body_acc=0.1), 0.005)
    s2 = _newest_sensors(ecu_bus, ecu)
    for k in range(1, 9):  # eight newer frames: an answer to s2 now comes too late
        link.send(dict(OUTPUTS, body_acc=0.1 + 0.01 * k), 0.005 + k * 1e-3)
    ecu_bus.send(_command(ecu, s2, 3, current=0.8))
    assert _held_current(link, 0.02) == 0.9
    rejected = link.rejections.as_dict()["by_message"]["CurrentCommand"]
    assert rejected["repeated"] == 1 and rejected["late_answer"] == 1
    assert link.command_errors == 7 and link.stats.commands_accepted == 3
    trace.close()
    lines = (tmp_path / "candump.log").read_text().splitlines()
    assert all(line.split()[1] == "vcan0" for line in lines)
    assert {line.split()[-1] for line in lines if " 110#" in line} == {"T"}
    assert {line.split()[-1] for line in lines if " 100#" in line} == {"R"}
    assert sum(" 100#" in line for line in lines) == 10  # every command received is logged
    reasons = [row.split(",")[-1] for row in
               (tmp_path / "candump.rejected.csv").read_text().splitlines()[1:]]
    assert sorted(reasons) == sorted(["implausible", "implausible", "echo_unknown", "wrong_crc",
                                      "wrong_length", "repeated",
                                      "late_answer"])


def test_a_flood_cannot_hold_the_tick(buses):
    bench_bus, ecu_bus = buses
    link = BusLink(bench_bus, FrameCodec(), None, False, 1.0, 1600.0,
                   policy=ReceptionPolicy(drain_frames=64, drain_s=0.5))
    for i in range(1000):
        ecu_bus.send(can.Message(arbitration_id=0x555, is_extended_id=False,
                                 data=i.to_bytes(8, "little")))
    for name in ("Sensors", "BenchStatus"):  # someone else on the bench's own IDs
        ecu_bus.send(FrameCodec().encode(name, dict.fromkeys(
            FrameCodec().layout(name).signal_names, 0)))
    link.command(0.0)
    assert link.stats.frames_received == 64 and link.stats.drain_budget_hits == 1
    for k in range(1, 16):
        link.command(k * 0.001)
    assert link.stats.frames_received == 1002  # the rest came within 16 ticks of 64 frames
    assert link.stats.drain_budget_hits == 15
    got = link.rejections.as_dict()
    assert got["foreign_ids"] == {"0x555": 1000}
    assert link.codec.counters["unknown_id"]["rx"] == 1000  # no 0x555 in the DBC
    assert got["by_message"] == {"Sensors": {"own_id": 1}, "BenchStatus": {"own_id": 1}}
    # the time budget ends a read as well, once the floor of a tick's own traffic is read
    slow = BusLink(bench_bus, FrameCodec(), None, False, 1.0, 1600.0,
                   policy=ReceptionPolicy(drain_frames=10_000, drain_s=0.0, drain_floor=8))
    for _ in range(100):
        ecu_bus.send(can.Message(arbitration_id=0x555, is_extended_id=False, data=bytes(8)))
    slow.command(0.0)
    assert slow.stats.frames_received == 8 and slow.stats.drain_budget_hits == 1
    # and after the run the backlog goes into the counts (and the trace)
    assert slow.read_backlog() == 92 and slow.rejections.foreign["0x555"] == 100


def test_heartbeat_carries_the_real_count_of_refused_commands(buses):
    bench_bus, ecu_bus = buses
    link = BusLink(bench_bus, FrameCodec(), None, False, 1.0, 1600.0,
                   policy=ReceptionPolicy(drain_s=1.0))
    ecu = FrameCodec()
    link.send(OUTPUTS, 0.0)
    s0 = _newest_sensors(ecu_bus, ecu)
    for _ in range(3):
        ecu_bus.send(_command(ecu, s0, 0, current=5.0))
    link.command(0.001)
    link.send_status({"bench_state": 1, "sim_time": 0.001, "overruns": 0,
                      "cmd_e2e_errors": link.command_errors})
    status = [ecu.decode(m) for m in iter(lambda: ecu_bus.recv(0.01), None)]
    assert status[-1].name == "BenchStatus" and status[-1].values["cmd_e2e_errors"] == 3


def test_a_secured_link_takes_only_authenticated_commands(buses):
    bench_bus, ecu_bus = buses
    key = bytes(range(16))
    link = BusLink(bench_bus, FrameCodec(), None, False, 1.0, 1600.0,
                   policy=ReceptionPolicy(secoc=SecOc(key), drain_s=1.0))
    ecu, ecu_secoc = FrameCodec(), SecOc(key)
    link.send(OUTPUTS, 0.0)
    sensors_frame = ecu_bus.recv(0.1)
    assert sensors_frame.is_fd and len(sensors_frame.data) == 20
    s0 = ecu.decode(ecu_secoc.verify(sensors_frame).authentic)
    assert s0.status.usable
    plain = _command(ecu, s0, 0, current=2.2)  # a correct CRC, counter and echo, no MAC
    ecu_bus.send(plain)
    forged = SecOc(bytes(16)).secure(_command(ecu, s0, 0, current=2.3))  # the wrong key
    ecu_bus.send(forged)
    assert link.command(0.001).failsafe  # nothing taken
    genuine = ecu_secoc.secure(_command(ecu, s0, 0, current=2.4))
    ecu_bus.send(genuine)
    assert _held_current(link, 0.002) == 2.4
    ecu_bus.send(genuine)  # the very same frame again
    link.command(0.003)
    rejected = link.rejections.as_dict()["by_message"]["CurrentCommand"]
    assert rejected == {"not_secured": 1, "bad_mac": 1, "replayed": 1}
