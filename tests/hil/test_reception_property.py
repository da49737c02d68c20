"""Random frames into both receivers (the bench's link and the ECU node), SecOC on and off:
no exception, and every frame they use obeys the rules, checked here from the rules themselves
(the CRC-8 over the documented bytes, the counter arithmetic, the plant's and the sensors'
ranges, the echo of a Sensors frame really sent, the CMAC of the documented layout)."""

from __future__ import annotations

import time
import uuid

import can
import pytest
from cryptography.hazmat.primitives import cmac
from cryptography.hazmat.primitives.ciphers import algorithms
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from can_protocol import FrameCodec, crc8_j1850
from can_protocol.secoc import SecOc
from ecu.factory import build_core
from ecu.node import EcuNode, NodeConfig
from hil.ecu_link.bus_link import BusLink
from hil.ecu_link.command_checks import ReceptionPolicy

KEY = bytes(range(16))
OUTPUTS = {"body_acc": 0.5, "wheel_acc": -2.0, "susp_defl": 0.01}
IDS = (0x100, 0x110, 0x111, 0x300, 0x310)
FD_LENGTHS = (12, 16, 20, 24, 64)


def _crc_ok(can_id: int, data: bytes) -> bool:
    """The CRC-8 SAE J1850 (checked against its catalogue and AUTOSAR's values in
    test_can_e2e.py) over the ID's two bytes and payload bytes 1..7."""
    return data[0] == crc8_j1850(bytes([can_id & 0xFF, can_id >> 8]) + data[1:8])


def _full_fv(truncated: int) -> int:
    """The 64-bit freshness value with these low 32 bits nearest this machine's clock [us]."""
    now = time.time_ns() // 1000
    base = now - now % 2**32 + truncated
    return min((base - 2**32, base, base + 2**32), key=lambda v: abs(v - now))


def _mac_ok(can_id: int, data: bytes, last_fv: dict) -> bool:
    """The MAC over the documented layout, and a freshness value above the last authentic
    one of that ID (which it then becomes)."""
    fv = _full_fv(int.from_bytes(data[8:12], "little"))
    c = cmac.CMAC(algorithms.AES(KEY))
    c.update(can_id.to_bytes(2, "big") + data[:8] + fv.to_bytes(8, "big"))
    if c.finalize()[:8] != data[12:20] or fv <= last_fv.get(can_id, -1):
        return False
    last_fv[can_id] = fv
    return True


class Frames:
    """Frames of every shape: random bytes on our IDs and others, wrong lengths, CAN FD,
    and well-formed frames with a good or bad CRC, any counter, any echo, any value; with
    SecOC some are secured with the right key."""

    def __init__(self, draw, codec: FrameCodec, sent: list, secoc: SecOc | None):
        self.draw, self.codec, self.sent, self.secoc = draw, codec, sent, secoc

    def any(self) -> can.Message:
        kind = self.draw(st.sampled_from(("random", "command", "sensors", "command", "sensors")))
        msg = getattr(self, kind)()
        if self.secoc is not None and len(msg.data) == 8 and self.draw(st.booleans()):
            msg = self.secoc.secure(msg)
        return msg

    def random(self) -> can.Message:
        fd = self.draw(st.booleans())
        n = self.draw(st.sampled_from(FD_LENGTHS) if fd else st.integers(0, 8))
        can_id = self.draw(st.sampled_from(IDS) | st.integers(0, 0x7FF))
        return can.Message(arbitration_id=can_id, is_extended_id=self.draw(st.booleans()),
                           data=self.draw(st.binary(min_size=n, max_size=n)), is_fd=fd,
                           check=False)

    def _framed(self, name: str, values: dict) -> can.Message:
        counter = self.draw(st.integers(0, 15))
        data = bytearray(self.codec.encode_payload(name, values, counter, strict=False))
        if self.draw(st.integers(0, 3)) == 0:
            data[0] ^= self.draw(st.integers(1, 255))
        return can.Message(arbitration_id=self.codec.frame_id(name), is_extended_id=False,
                           data=bytes(data), check=False)

    def command(self) -> can.Message:
        if self.sent and self.draw(st.integers(0, 3)):
            echo = self.draw(st.sampled_from(self.sent[-10:]))
        else:
            echo = (self.draw(st.integers(0, 15)), self.draw(st.integers(0, 255)))
        return self._framed("CurrentCommand", {
            "current": self.draw(st.floats(0, 3.5) | st.floats(0, 6.5535)),
            "c_demand": self.draw(st.floats(1200, 3500) | st.floats(0, 6553.5)),
            "sensor_counter": echo[0], "sensor_crc": echo[1],
            "ecu_state": self.draw(st.sampled_from((0, 0, 0, 1, 2, 3))), "sensors_ideal": 0})

    def sensors(self) -> can.Message:
        return self._framed("Sensors", {
            "body_acc": self.draw(st.floats(-65.5, 65.5)),
            "wheel_acc": self.draw(st.floats(-655, 655)),
            "susp_defl": self.draw(st.floats(-0.327, 0.327))})


class SequenceRule:
    """The counter rule of the strict E2E receiver, from its definition: a step of 1..3 from
    the last frame used, or a third frame in a row continuing a new sequence."""

    def __init__(self) -> None:
        self.last: int | None = None
        self.new_run: list[int] = []

    def seen(self, counter: int) -> None:
        """A frame with a good CRC arrived (used or not)."""
        if self.last is not None and not 0 <= (counter - self.last) % 16 <= 3:
            follows = self.new_run and counter == (self.new_run[-1] + 1) % 16
            self.new_run = [*self.new_run, counter] if follows else [counter]

    def allows(self, counter: int) -> bool:
        if self.last is None or 1 <= (counter - self.last) % 16 <= 3:
            return True
        return len(self.new_run) >= 3 and self.new_run[-1] == counter

    def used(self, counter: int) -> None:
        self.last, self.new_run = counter, []


def _buses():
    channel = f"prop-{uuid.uuid4().hex}"
    return (can.Bus(interface="virtual", channel=channel),
            can.Bus(interface="virtual", channel=channel))


def _authentic(msg: can.Message, secured: bool, last_fv: dict) -> bytes | None:
    """The 8 bytes that reach E2E, or None when the frame may not be used at all."""
    data = bytes(msg.data)
    if secured:
        if not (msg.is_fd and len(data) == 20 and _mac_ok(msg.arbitration_id, data, last_fv)):
            return None
        return data[:8]
    return data if len(data) == 8 else None


@pytest.mark.parametrize("secured", [False, True])
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_the_bench_uses_only_commands_that_obey_the_rules(secured: bool, data) -> None:
    bench_bus, ecu_bus = _buses()
    try:
        secoc = SecOc(KEY) if secured else None
        link = BusLink(bench_bus, FrameCodec(), None, False, 1.0, 1600.0, watchdog_s=10.0,
                       policy=ReceptionPolicy(secoc=secoc))
        codec, sent = FrameCodec(), []
        rule, last_fv = SequenceRule(), {}
        frames = Frames(data.draw, codec, sent, SecOc(KEY) if secured else None)
        for k in range(data.draw(st.integers(1, 40))):
            if data.draw(st.integers(0, 2)) == 0:
                link.send(dict(OUTPUTS, body_acc=0.01 * k), k * 1e-3)
                frame = ecu_bus.recv(0.1)
                plain = SecOc(KEY).verify(frame).authentic if secured else frame
                sent.append((codec.counter_of(plain), codec.crc_of(plain)))
            msg = frames.any()
            raw = bytes(msg.data)
            ours = msg.arbitration_id == 0x100 and not msg.is_extended_id
            authentic = _authentic(msg, secured, last_fv) if ours else None
            if authentic is not None and _crc_ok(0x100, authentic):
                rule.seen(authentic[1] & 0x0F)
            before = (link.stats.commands_accepted, link.stats.ecu_failsafe_commands)
            ecu_bus.send(msg)
            link.command(k * 1e-3 + 5e-4)
            took = link.stats.commands_accepted > before[0]
            in_sequence = link.stats.ecu_failsafe_commands > before[1]
            if not (took or in_sequence):
                continue
            # from here on, first principles: the frame the bench used must obey every rule
            assert ours and authentic is not None and _crc_ok(0x100, authentic), raw.hex()
            counter = authentic[1] & 0x0F
            assert rule.allows(counter), (rule.last, rule.new_run, counter)
            rule.used(counter)
            values = codec.decode_payload("CurrentCommand", authentic)
            assert 0 <= values["current"] <= 3.5 and 1200 <= values["c_demand"] <= 3500
            echo = (values["sensor_counter"], values["sensor_crc"])
            if took:
                # one of the last 8 Sensors frames (answered already or not: an ECU on its
                # own, faster clock answers one twice)
                assert echo in sent[-8:]
            else:
                assert values["ecu_state"] == 1  # the ECU's own failsafe command
    finally:
        bench_bus.shutdown()
        ecu_bus.shutdown()


@pytest.mark.parametrize("secured", [False, True])
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_the_ecu_uses_only_sensor_frames_that_obey_the_rules(secured: bool, data) -> None:
    node_bus, bench_bus = _buses()
    try:
        node = EcuNode(node_bus, FrameCodec(), build_core("passive", "estimated",
                                                          with_mr_model=False),
                       NodeConfig(watchdog=10.0), secoc=SecOc(KEY) if secured else None)
        codec, rule, last_fv = FrameCodec(), SequenceRule(), {}
        frames = Frames(data.draw, codec, [], SecOc(KEY) if secured else None)
        for k in range(data.draw(st.integers(1, 40))):
            msg = frames.any()
            ours = msg.arbitration_id == 0x110 and not msg.is_extended_id
            authentic = _authentic(msg, secured, last_fv) if ours else None
            if authentic is not None and _crc_ok(0x110, authentic):
                rule.seen(authentic[1] & 0x0F)
            before = node.sensor_frames
            node.handle(msg, k * 1e-3)
            node.poll(k * 1e-3)
            if node.sensor_frames == before:
                continue
            assert ours and authentic is not None and _crc_ok(0x110, authentic)
            counter = authentic[1] & 0x0F
            assert rule.allows(counter)
            rule.used(counter)
            v = codec.decode_payload("Sensors", authentic)
            assert abs(v["body_acc"]) <= 50 and abs(v["wheel_acc"]) <= 500
            assert abs(v["susp_defl"]) <= 0.25
        while (answer := bench_bus.recv(0)) is not None:  # every answer is one of ours
            assert answer.arbitration_id in (0x100, 0x300)
            assert answer.is_fd == secured
    finally:
        node_bus.shutdown()
        bench_bus.shutdown()
