#!/usr/bin/env python3
"""An intruder on the run's bus: it listens, learns the genuine traffic and injects forgeries.

::

    python tools/can_intruder.py --interface udp_multicast --channel 239.74.1.2 \\
        --plan default --gap 0.01 --log intruder.jsonl [--duration 10]

The bus options are python-can's own, as for ``hil-run`` (``--bus-kwargs port=...``, python-can's
config file and ``CAN_*`` environment included; refused in one line where the interface cannot
take them); on SocketCAN the intruder's socket is always CAN FD, to hear the run's CAN FD frames.

It knows everything but the key: the DBC, the E2E scheme, the counters and CRCs it sniffs,
and, once it hears CAN FD frames of 20 bytes, the SecOC layout (it then sends its forgeries
in that layout, with a fresh freshness value and a MAC of random bytes). It starts its plan at
the first genuine CurrentCommand it hears. Kinds (each ``count`` frames, ``gap`` apart):

==================  ========  ===============================================================
kind                to        the frame
==================  ========  ===============================================================
``bad_crc``         bench     a command with the next counter, a current of 1.2345 A and a
                              wrong CRC
``counter_jump``    bench     a command with a valid CRC, a counter 8 ahead of the genuine one
``wrong_dlc``       bench     the first 5 bytes of the newest genuine command
``overcurrent``     bench     a DBC-valid command of 6.5535 A, valid CRC, counter 2 ahead
                              (in sequence whether or not the genuine next one came first)
``replay``          bench     genuine commands recorded earlier in the run, byte for byte
``spoof_sensors``   ECU       Sensors frames with a valid CRC and the bench's next counter,
                              sent right after the bench's own: plausible values, and every
                              other one 60 g (588 m/s2) of wheel acceleration
``classic``         bench     (only when the run is secured) a classic command in sequence
                              with a valid CRC: what a sender without SecOC would send
``burst``           bench     three commands at once, right after a genuine one, the counter
                              8, 9 and 10 ahead, valid CRC, the newest Sensors counter and CRC
                              echoed, 2.7183 A: what a resync rule takes for a restart
``spoof``           ECU       a Sensors frame right after the bench's own, with the next
                              counter and a valid CRC, all values plausible but extreme (the
                              car at rest): 40 m/s2 body, 400 m/s2 wheel, 0.2 m deflection
``race``            bench     a command the moment a genuine Sensors frame is heard, before
                              the ECU's answer: the next counter, valid CRC, that frame's
                              counter and CRC echoed, 3.3333 A
``flood``           -         ``--flood-frames`` frames of ID 0x555 as fast as it can, for
                              ``--flood-seconds`` at most (with ``--flood-cangen``:
                              can-utils' ``cangen -g 0``, much faster than Python)
==================  ========  ===============================================================

Every injected frame is written to ``--log`` as one JSON line (``t``: the wall clock just
before it was sent, ``kind``, ``to``, ``id``, ``data`` in hex, ``fd``); the flood as one
line with its count. A summary line with the counts per kind closes the log. The tests read
it to tell forged frames from genuine ones.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.modules.setdefault("asammdf", None)  # python-can's MF4 writer: start-up we do not need

import can  # noqa: E402

from can_protocol import CanProtocolError, FrameCodec  # noqa: E402
from can_protocol.bus_options import (  # noqa: E402
    CanBusOptions,
    add_bus_options,
    node_options,
    open_checked,
)
from can_protocol.e2e import COUNTER_MODULO, next_counter  # noqa: E402
from can_protocol.secoc import AUTHENTIC_LENGTH, FV_BYTES, MAC_BYTES, SECURED_LENGTH  # noqa: E402

FLOOD_ID = 0x555
FORGED_CURRENT = 1.2345  # A: a value the bench must never apply
OVERCURRENT = 6.5535  # A: the largest current the DBC can carry
BURST_CURRENT = 2.7183  # A: the burst's command
RACE_CURRENT = 3.3333  # A: the race's command
SIXTY_G = 588.0  # m/s2
#: Plausible but extreme sensor values (within ecu.plausibility.SensorLimits).
SPOOF_VALUES = {"body_acc": 40.0, "wheel_acc": 400.0, "susp_defl": 0.2}
KINDS = ("bad_crc", "counter_jump", "wrong_dlc", "overcurrent", "replay", "spoof_sensors",
         "classic", "flood", "burst", "spoof", "race")
#: The default plan: (kind, start after arming [periods of --gap], frames); replay last,
#: flood at the end (the run must recover after it).
DEFAULT_PLAN = (("bad_crc", 10, 8), ("counter_jump", 20, 8), ("wrong_dlc", 30, 8),
                ("overcurrent", 40, 8), ("spoof_sensors", 50, 8), ("classic", 60, 8),
                ("replay", 70, 16), ("flood", 90, 1))


@dataclass
class Sniffed:
    """What the intruder learnt of the genuine traffic."""

    secured: bool = False
    command: dict | None = None  # newest genuine command's values, counter, frame
    command_counter: int = -1
    sensors_counter: int = -1
    sensors_crc: int = 0
    recorded: list[bytes] = field(default_factory=list)  # genuine command frames, for replay
    seen_command: bool = False


class Intruder:
    """Listen and inject on one bus; see the module's table for the kinds."""

    def __init__(self, bus: can.BusABC, log_path: Path, gap_s: float, flood_frames: int,
                 rng: random.Random, flood_s: float = 1.0, cangen_channel: str | None = None):
        self.bus = bus
        self.codec = FrameCodec()
        self.cmd_id = self.codec.frame_id("CurrentCommand")
        self.sensors_id = self.codec.frame_id("Sensors")
        self.gap_s = gap_s
        self.flood_frames = flood_frames
        self.flood_s = flood_s
        self.cangen_channel = cangen_channel
        self.rng = rng
        self.sniffed = Sniffed()
        self.mine: set[bytes] = set()  # what we sent (UDP hands it back to us)
        self.counts = dict.fromkeys(KINDS, 0)
        self._log = open(log_path, "w")  # noqa: SIM115 - closed in close()
        self._spoof_n = 0

    # -- listening ---------------------------------------------------------------------
    def _learn(self, msg: can.Message) -> str | None:
        """Take one frame in; the name of a genuine frame of interest, else None."""
        data = bytes(msg.data)
        if data in self.mine or msg.is_extended_id or msg.is_error_frame:
            return None
        if msg.arbitration_id not in (self.cmd_id, self.sensors_id):
            return None
        if msg.is_fd and len(data) == SECURED_LENGTH:
            self.sniffed.secured = True
        authentic = data[:AUTHENTIC_LENGTH]
        if len(authentic) != AUTHENTIC_LENGTH:
            return None
        frame = can.Message(arbitration_id=msg.arbitration_id, data=authentic, is_fd=False,
                            is_extended_id=False)
        s = self.sniffed
        if msg.arbitration_id == self.sensors_id:
            s.sensors_counter = self.codec.counter_of(frame)
            s.sensors_crc = self.codec.crc_of(frame)
            return "Sensors"
        s.command = self.codec.decode_payload("CurrentCommand", authentic)
        s.command_counter = self.codec.counter_of(frame)
        s.seen_command = True
        if len(s.recorded) < 64:
            s.recorded.append(data)
        return "CurrentCommand"

    def listen(self, until: float, stop_at: str | None = None) -> bool:
        """Read frames until ``until`` (monotonic); True as soon as a genuine ``stop_at``
        frame arrives."""
        while (left := until - time.monotonic()) > 0:
            try:
                msg = self.bus.recv(min(left, 0.05))
            except can.CanError:
                continue
            if msg is not None and self._learn(msg) == stop_at and stop_at is not None:
                return True
        return False

    def catch_up(self, max_frames: int = 10_000) -> int:
        """Read the frames that came before now (at most ``max_frames``): a slow intruder
        has a backlog, and the newest frame it has read may be several periods old (a
        "jump" of 8 from a counter 6 behind lands in sequence). It stops at the first frame
        that came after it began, so an intruder that reads only as fast as the bus carries
        (an emulated CPU) is not held here. The number read."""
        began = time.time()  # the clock of the bus's receive timestamps
        for n in range(max_frames):
            try:
                msg = self.bus.recv(0.0)
            except can.CanError:  # a datagram that is no frame
                continue
            if msg is None:
                return n
            self._learn(msg)
            if msg.timestamp >= began:
                return n + 1
        return max_frames

    # -- building ----------------------------------------------------------------------
    def _command(self, counter_ahead: int, current: float, crc_xor: int = 0) -> bytes:
        s = self.sniffed
        values = dict(s.command or {})
        values.update(current=current, sensor_counter=max(s.sensors_counter, 0),
                      sensor_crc=s.sensors_crc)
        payload = bytearray(self.codec.encode_payload(
            "CurrentCommand", values, (s.command_counter + counter_ahead) % COUNTER_MODULO,
            strict=False))
        payload[0] ^= crc_xor
        return bytes(payload)

    def _secure_like(self, payload: bytes) -> tuple[bytes, bool]:
        """The frame as this bus carries it: the SecOC layout with a fresh FV and a random
        MAC once the run is secured, else the payload itself."""
        if not self.sniffed.secured or len(payload) != AUTHENTIC_LENGTH:
            return payload, False
        fv = (time.time_ns() // 1000) % (1 << (8 * FV_BYTES))
        return (payload + fv.to_bytes(FV_BYTES, "little") + self.rng.randbytes(MAC_BYTES),
                True)

    def _send(self, kind: str, can_id: int, data: bytes, fd: bool, to: str) -> None:
        msg = can.Message(arbitration_id=can_id, data=data, is_extended_id=False, is_fd=fd,
                          bitrate_switch=fd, check=False)
        t = time.time()  # before the send: the frame is on the bus after this
        self.bus.send(msg)
        self.mine.add(data)
        self.counts[kind] += 1
        self._log.write(json.dumps({"t": t, "kind": kind, "to": to,
                                    "id": f"{can_id:03X}", "data": data.hex(), "fd": fd})
                        + "\n")

    # -- the kinds ---------------------------------------------------------------------
    def inject(self, kind: str) -> None:
        """One frame of ``kind`` (for ``flood``: the whole flood)."""
        action: Callable[[], None] = getattr(self, f"_inject_{kind}")
        action()

    def _after(self, name: str) -> None:
        """Wait (at most 20 periods) for the next genuine ``name`` frame, then read what is
        still waiting: the counters are the newest the bus has carried."""
        self.listen(time.monotonic() + 20 * self.gap_s, stop_at=name)
        self.catch_up()

    def _inject_bad_crc(self) -> None:
        self._after("CurrentCommand")
        data, fd = self._secure_like(self._command(1, FORGED_CURRENT, crc_xor=0xA5))
        self._send("bad_crc", self.cmd_id, data, fd, "bench")

    def _inject_counter_jump(self) -> None:
        self._after("CurrentCommand")
        data, fd = self._secure_like(self._command(8, FORGED_CURRENT))
        self._send("counter_jump", self.cmd_id, data, fd, "bench")

    def _inject_wrong_dlc(self) -> None:
        self._after("CurrentCommand")
        self._send("wrong_dlc", self.cmd_id, self._command(1, FORGED_CURRENT)[:5], False,
                   "bench")

    def _inject_overcurrent(self) -> None:
        self._after("CurrentCommand")
        for ahead in (2, 3, 4):
            data, fd = self._secure_like(self._command(ahead, OVERCURRENT))
            self._send("overcurrent", self.cmd_id, data, fd, "bench")

    def _inject_classic(self) -> None:
        if not self.sniffed.secured:
            return
        self._after("CurrentCommand")
        self._send("classic", self.cmd_id, self._command(1, FORGED_CURRENT), False, "bench")

    def _inject_replay(self) -> None:
        recorded = self.sniffed.recorded
        if recorded:
            data = recorded[self.counts["replay"] % len(recorded)]
            self._send("replay", self.cmd_id, data, len(data) == SECURED_LENGTH, "bench")

    def _inject_spoof_sensors(self) -> None:
        self._after("Sensors")
        s = self.sniffed
        wheel = SIXTY_G if self._spoof_n % 2 else 30.0
        self._spoof_n += 1
        payload = self.codec.encode_payload(
            "Sensors", {"body_acc": 3.0, "wheel_acc": wheel, "susp_defl": 0.02},
            next_counter(s.sensors_counter))
        data, fd = self._secure_like(payload)
        self._send("spoof_sensors", self.sensors_id, data, fd, "ecu")

    def _inject_burst(self) -> None:
        self._after("CurrentCommand")
        for ahead in (8, 9, 10):
            data, fd = self._secure_like(self._command(ahead, BURST_CURRENT))
            self._send("burst", self.cmd_id, data, fd, "bench")

    def _inject_spoof(self) -> None:
        self._after("Sensors")
        payload = self.codec.encode_payload("Sensors", SPOOF_VALUES,
                                            next_counter(self.sniffed.sensors_counter))
        data, fd = self._secure_like(payload)
        self._send("spoof", self.sensors_id, data, fd, "ecu")

    def _inject_race(self) -> None:
        """At the next genuine Sensors frame (not its backlog: the race is against the
        answer to the newest one), a command answering it."""
        self.listen(time.monotonic() + 20 * self.gap_s, stop_at="Sensors")
        data, fd = self._secure_like(self._command(1, RACE_CURRENT))
        self._send("race", self.cmd_id, data, fd, "bench")

    def _inject_flood(self) -> None:
        if self.cangen_channel is not None:
            self._flood_with_cangen()
            return
        rnd = os.urandom
        sent = 0
        t0 = time.time()
        for i in range(self.flood_frames):
            if i % 256 == 0 and time.time() - t0 > self.flood_s:
                break
            try:
                self.bus.send(can.Message(arbitration_id=FLOOD_ID, data=rnd(8),
                                          is_extended_id=False, check=False))
                sent += 1
            except can.CanError:  # a full socket buffer: the flood is what it is
                pass
        self.counts["flood"] += sent
        self._log.write(json.dumps({"t": t0, "t_end": time.time(), "kind": "flood",
                                    "to": "-", "id": f"{FLOOD_ID:03X}", "frames": sent})
                        + "\n")

    def _flood_with_cangen(self) -> None:
        """``cangen -g 0``: its frames are counted as all of ``--flood-frames`` when it ends on
        its own, as unknown (-1) when the time limit stopped it."""
        cmd = ["cangen", self.cangen_channel, "-g", "0", "-I", f"{FLOOD_ID:X}", "-L", "8",
               "-D", "r", "-n", str(self.flood_frames)]
        t0 = time.time()
        try:
            done = subprocess.run(cmd, timeout=self.flood_s, capture_output=True)
            sent = self.flood_frames if done.returncode == 0 else -1
        except subprocess.TimeoutExpired:
            sent = -1
        self.counts["flood"] += max(sent, 0)
        self._log.write(json.dumps({"t": t0, "t_end": time.time(), "kind": "flood", "to": "-",
                                    "id": f"{FLOOD_ID:03X}", "frames": sent,
                                    "by": "cangen"}) + "\n")

    def armed(self) -> None:
        """Log the genuine command that started the plan."""
        s = self.sniffed
        self._log.write(json.dumps({"t": time.time(), "armed_by": s.recorded[-1].hex(),
                                    "counter": s.command_counter}) + "\n")

    def close(self) -> None:
        self._log.write(json.dumps({"summary": self.counts,
                                    "secured": self.sniffed.secured}) + "\n")
        self._log.close()


def parse_plan(text: str) -> list[tuple[str, int, int]]:
    """``default`` or ``kind:start:count,...`` (start in periods of --gap)."""
    if text == "default":
        return list(DEFAULT_PLAN)
    plan = []
    for item in text.split(","):
        kind, start, count = item.split(":")
        if kind not in KINDS:
            raise SystemExit(f"can_intruder: unknown kind {kind!r}; one of {', '.join(KINDS)}")
        plan.append((kind, int(start), int(count)))
    return plan


def run(intruder: Intruder, plan: list[tuple[str, int, int]], arm_timeout_s: float) -> int:
    """Wait for the run, then play the plan; 0 when the plan was played, 1 when the run never
    showed up."""
    if not intruder.listen(time.monotonic() + arm_timeout_s, stop_at="CurrentCommand"):
        return 1
    intruder.armed()
    t0 = time.monotonic()
    gap = intruder.gap_s
    events = sorted((start + i, kind) for kind, start, count in plan for i in range(count))
    for slot, kind in events:
        intruder.listen(t0 + slot * gap)
        intruder.inject(kind)
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_bus_options(ap, "the run's CAN bus (python-can's options)")
    ap.add_argument("--plan", default="default", help="default, or kind:start:count,...")
    ap.add_argument("--gap", type=float, default=0.01, help="seconds between injections")
    ap.add_argument("--flood-frames", type=int, default=100_000)
    ap.add_argument("--flood-seconds", type=float, default=1.0)
    ap.add_argument("--flood-cangen", action="store_true",
                    help="flood with can-utils' cangen (SocketCAN only)")
    ap.add_argument("--arm-timeout", type=float, default=120.0,
                    help="seconds to wait for the run's first command")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--log", type=Path, required=True)
    args = ap.parse_args(argv)
    codec = FrameCodec()  # it listens to the two messages it forges, nothing else
    try:
        given = CanBusOptions.from_namespace(args)
        # on SocketCAN an FD socket, to hear CAN FD frames (SecOC, --fd) too
        options = node_options(given, needs_fd=given.resolved().interface == "socketcan")
        bus = open_checked(options, receive_ids=(codec.frame_id("CurrentCommand"),
                                                 codec.frame_id("Sensors")))
    except CanProtocolError as exc:
        print(f"can_intruder: error: {exc}", file=sys.stderr)
        return 2
    intruder = Intruder(bus, args.log, args.gap, args.flood_frames, random.Random(args.seed),
                        args.flood_seconds, options.channel if args.flood_cangen else None)
    try:
        status = run(intruder, parse_plan(args.plan), args.arm_timeout)
    finally:
        intruder.close()
        bus.shutdown()
    print(f"can_intruder: {json.dumps(intruder.counts)}", flush=True)
    return status


if __name__ == "__main__":
    sys.exit(main())
