"""The ECU node with a second sender on the bus: spoofed Sensors, a burst in its own
sequence, frames on the ECU's own ID. The node drives its failsafe output while the
conflict lasts, flags it in EcuStatus and takes the bench back only after TRUST_AFTER
clean frames."""

from __future__ import annotations

import can
from test_node import SAMPLE, Rig

from can_protocol import ECU_STATES, EcuFault
from can_protocol.intrusion import TRUST_AFTER

SPOOF = {"body_acc": 3.0, "wheel_acc": 30.0, "susp_defl": 0.02}  # plausible, not the car's
DT = 0.001


def _genuine(r: Rig, k: int, t: float):
    """The bench's frame of tick ``k`` (values that differ every tick), handled at ``t``."""
    frame = r.sensors(dict(SAMPLE, body_acc=0.01 * k))
    answer = r.node.handle(frame, t)
    r.node.poll(t)
    return frame, answer


def _commands(r: Rig) -> list:
    return [f for f in r.received() if f.name == "CurrentCommand"]


def _status(r: Rig, t: float):
    r.node.send_status()
    return [f for f in r.received() if f.name == "EcuStatus"][-1].values


def test_spoofed_sensors_put_the_ecu_in_failsafe_until_the_bench_is_clean_again() -> None:
    r = Rig("skyhook", watchdog=0.02)
    try:
        for k in range(20):
            _genuine(r, k, k * DT)
        t = 20 * DT
        # the forger sends the bench's next counter right after the bench's frame: E2E
        # cannot tell, the node answers it once
        frame, _ = _genuine(r, 20, t)
        spoof = can.Message(arbitration_id=0x110, is_extended_id=False,
                            data=r.bench.encode_payload("Sensors", SPOOF,
                                                        (r.bench.counter_of(frame) + 1) % 16))
        assert r.node.handle(spoof, t + 1e-4) is not None
        _commands(r)
        # the bench's own frame of that counter comes: a duplicate, the second sender seen
        _, answer = _genuine(r, 21, t + DT)
        assert answer is None and r.node.state == "failsafe"
        cmds = _commands(r)
        assert cmds and all(c.values["ecu_state"] == ECU_STATES["failsafe"] for c in cmds)
        assert cmds[-1].values["current"] == r.node.config.failsafe_current
        status = _status(r, t + DT)
        assert status["fault_codes"] & EcuFault.UNTRUSTED_FRAME
        assert not status["fault_codes"] & EcuFault.SENSOR_TIMEOUT  # the sensors are alive
        # the clean frames that follow: no answer until TRUST_AFTER of them in a row
        answers = [_genuine(r, 22 + i, t + (2 + i) * DT)[1] for i in range(TRUST_AFTER)]
        assert answers[:-1] == [None] * (TRUST_AFTER - 1) and answers[-1] is not None
        assert r.node.state == "normal"
        s = r.node.summary()
        marks = s["intrusion"]["Sensors"]["marks"]
        assert marks["duplicate_counter"]["count"] == 1
        assert s["intrusion"]["Sensors"]["id"] == "0x110"
        assert s["untrusted_entries"] == 1 and s["failsafe_entries"] == 0
        assert s["rejected"]["by_message"]["Sensors"] == {"repeated": 1,
                                                          "untrusted": TRUST_AFTER - 1}
        _status(r, t + 40 * DT)  # the refusals' bit, latched for one status period
        assert not _status(r, t + 41 * DT)["fault_codes"] & EcuFault.UNTRUSTED_FRAME
    finally:
        r.close()


def test_a_burst_in_its_own_sequence_is_never_followed_and_puts_the_ecu_in_failsafe() -> None:
    r = Rig("passive", watchdog=1.0)
    try:
        for k in range(10):
            _genuine(r, k, k * DT)
        t = 10 * DT
        for i in range(3):  # the old rule took three in a row as a restart
            payload = r.bench.encode_payload("Sensors", SPOOF, (9 + 8 + i) % 16)
            msg = can.Message(arbitration_id=0x110, is_extended_id=False, data=payload)
            assert r.node.handle(msg, t + i * 1e-5) is None
        _, answer = _genuine(r, 10, t + DT)
        assert answer is None and r.node.state == "failsafe"
        s = r.node.summary()
        assert s["intrusion"]["Sensors"]["marks"]["interleaved"]["count"] == 3
        assert s["e2e"]["wrong_sequence"] == 3 and s["untrusted_entries"] == 1
    finally:
        r.close()


def test_frames_on_the_ecus_own_id_are_named_and_flagged() -> None:
    r = Rig("passive")
    try:
        _genuine(r, 0, 0.0)
        forged = r.bench.encode("CurrentCommand", {
            "current": 2.7183, "c_demand": 2000.0, "sensor_counter": 0, "sensor_crc": 0,
            "ecu_state": 0, "sensors_ideal": 0})
        for i in range(4):
            r.node.handle(forged, 0.0005 + i * 1e-4)
        s = r.node.summary()
        assert s["intrusion"]["CurrentCommand"]["marks"]["own_id"]["count"] == 4
        assert s["rejected"]["by_message"]["CurrentCommand"] == {"own_id": 4}
        assert r.node.state != "failsafe"  # the ECU's inputs are clean: it goes on
        assert _status(r, 0.001)["fault_codes"] & EcuFault.UNTRUSTED_FRAME
    finally:
        r.close()


def test_frames_refused_as_implausible_leave_no_mark_of_a_second_sender() -> None:
    """A plant outside the ECU's range (one sender): its frames are refused and leave E2E's
    sequence where it was, the watch's too; when they come back in range nothing is marked
    (seen on a third party's FMU before: 'duplicate counter 2')."""
    r = Rig("passive", watchdog=1.0)
    try:
        for k in range(10):
            _genuine(r, k, k * DT)
        for k in range(10, 60):  # 50 frames of 60 g: refused
            r.node.handle(r.sensors(dict(SAMPLE, body_acc=60.0 + 0.01 * k)), k * DT)
        answers = [_genuine(r, k, k * DT)[1] for k in range(60, 100)]
        s = r.node.summary()
        assert s["intrusion"] == {} and s["untrusted_entries"] == 0
        assert s["rejected"]["by_message"]["Sensors"]["implausible"] >= 3
        assert answers[-1] is not None  # the ECU follows the bench again
    finally:
        r.close()
