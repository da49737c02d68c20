"""The ECU's CAN node: sensor frames in, current commands out, watchdog, failsafe, status.

:class:`EcuNode` holds all the logic and no I/O loop of its own beyond :meth:`EcuNode.run`,
so tests drive it frame by frame with :meth:`handle` and :meth:`poll` and their own clock.

Behaviour (the CAN contract is ``can_protocol/suspension.dbc``, see docs/can.md):

- Each usable (E2E ``OK`` or ``LOST``) ``Sensors`` frame is answered at once with a
  ``CurrentCommand`` that echoes its counter. With ``sensors="ideal"`` the answer waits for
  the ``SensorsTrueVel`` frame the bench sends right after it (the pair is one tick); if that
  does not come within half a tick, or the next ``Sensors`` comes first, the pending frame is
  answered with the last true velocities (fault ``TRUEVEL_MISSING``).
- Receiving (docs/can.md, "Receiving"): only the IDs the node consumes reach it (the kernel
  filters on SocketCAN; the node itself elsewhere); others are counted per ID. A frame passes
  SecOC (with a key), E2E (length, CRC, counter within the maximum step) and the range of
  :class:`ecu.plausibility.SensorLimits`, or it is refused, counted by kind
  (:mod:`can_protocol.reception`), never answered, and sets a fault bit; a refused frame
  leaves the counter sequence as it was. A Sensors frame that waited longer than
  ``ECHO_WINDOW`` ticks in the socket (the node fell behind) is not answered either: the
  bench would not take the answer.
- Watchdog: armed by the first usable ``Sensors`` frame. Without a usable one for longer than
  ``watchdog`` the node enters failsafe: it commands ``failsafe_current`` every
  ``failsafe_period``, sets ``SENSOR_TIMEOUT``, and counts the entry. The first usable frame
  ends failsafe (counted as an exit); the estimator is reset, since its state is stale.
  A frame counts from when it came (its receive timestamp), not when the node read it: one
  that waited too long to be answered still shows the sensors alive, the node itself held up
  (counted, ``held_up``); the loop reads what waits in the socket before the watchdog decides.
  Time the node itself was not run (a wait that ended more than ``NOT_RUN_S`` late; the loop
  waits at most a quarter of the watchdog time at once) does not count (``not_run``).
- ``EcuStatus`` every ``status_period`` (10 Hz), and once more at shutdown.
- Frames of IDs the node does not consume are ignored (its own ones come back only over a
  UDP multicast bus that cannot block its own source: ``can_protocol.transport``); frames
  someone else sends on the node's own IDs are counted (``own_id``).
- Timing (:mod:`ecu.timing`, ``NodeConfig.timing``): a compute delay holds each command that
  long before it is sent; with its own period the node answers no frame but runs its task on
  its own clock with the newest sample (the ``sensor_counter`` it echoes is that sample's).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import can
import numpy as np

from can_protocol import (
    BENCH_STATES,
    CONTROLLER_IDS,
    ECU_STATES,
    EcuFault,
    FrameCodec,
    SignalRangeError,
)
from can_protocol.codec import Decoded
from can_protocol.e2e import E2EStatus
from can_protocol.intrusion import Mark, SenderWatch
from can_protocol.reception import (
    ECHO_WINDOW,
    OwnEchoes,
    Reject,
    Rejections,
    reject_of_status,
)
from can_protocol.secoc import SecOc
from can_protocol.transport import hears_own_frames, set_receive_filter
from ecu.core import EcuCore
from ecu.errors import EcuError
from ecu.factory import SENSOR_MODES
from ecu.plausibility import SensorLimits
from ecu.timing import CommandQueue, EcuTiming, TaskClock, receive_spin_s

__all__ = ["EcuNode", "NodeConfig"]

_SAT8 = 255
_TURNAROUND_SAMPLES = 200_000
#: Frames the loop reads at most, while the watchdog is due, before it decides (a flood of
#: frames that feed nothing cannot hold the decision off for longer).
_READ_BEFORE_WATCHDOG = 1000
#: A wait that ends later than this after it was due [s]: the node was not run meanwhile
#: (its CPU paused, e.g. by a VM's host), and its watchdog does not count that span.
NOT_RUN_S = 0.001
_FAULT_OF = {Reject.WRONG_CRC: EcuFault.CRC_ERROR, Reject.REPEATED: EcuFault.REPEATED_FRAME,
             Reject.IMPLAUSIBLE: EcuFault.IMPLAUSIBLE, Reject.STALE_INPUT: EcuFault.NONE}


#: BenchStatus states after which the bench sends no more Sensors frames.
_BENCH_FINISHED = {BENCH_STATES[k] for k in ("stopping", "done", "error")}


@dataclass(frozen=True)
class NodeConfig:
    """Settings of one ECU node (SI units)."""

    sensors: str = "estimated"  # "estimated" or "ideal"
    rate: float = 1000.0  # nominal tick [Hz]; 1/rate is the estimator's dt
    failsafe_current: float = 1.0  # [A]
    failsafe_c_demand: float | None = None  # [N s/m]; None: the core's c_passive
    watchdog: float = 0.020  # [s]
    failsafe_period: float = 0.010  # [s]
    status_period: float = 0.100  # [s]
    timing: EcuTiming = EcuTiming()  # compute delay and own period (default: answer at once)
    # polling around each expected Sensors frame [s] (None: ecu.timing.receive_spin_s(1/rate),
    # 0: always block); event-driven nodes only
    receive_spin: float | None = None

    @property
    def max_input_age(self) -> float:
        """Longest a Sensors frame may have waited in the socket to be answered [s]: the
        bench takes no answer later than ``ECHO_WINDOW`` ticks."""
        return ECHO_WINDOW / self.rate

    def __post_init__(self) -> None:
        if self.sensors not in SENSOR_MODES:
            raise ValueError(f"sensors must be one of {', '.join(SENSOR_MODES)}, got "
                             f"{self.sensors!r}")
        spin = self.receive_spin
        if spin is not None and not (math.isfinite(spin) and spin >= 0):
            raise ValueError(f"receive_spin must be >= 0 s, got {spin!r}")
        for name in ("rate", "watchdog", "failsafe_period", "status_period"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be > 0, got {value!r}")
        if not (math.isfinite(self.failsafe_current) and self.failsafe_current >= 0):
            raise ValueError(f"failsafe_current must be >= 0 A, got {self.failsafe_current!r}")


class EcuNode:
    """ECU node over any python-can bus.

    Args:
        bus: an open python-can bus (sends go through ``bus.send``).
        codec: the frame codec (its counters are the node's E2E counts).
        core: the ECU computation (estimation, law, inverse MR model).
        config: node settings.
        clock: monotonic clock [s] used by :meth:`run`.
        secoc: authenticate frames (sent and received) with this key holder; None: off.
        limits: the range of sensor values accepted.
        wall_clock: the clock of the frames' receive timestamps [s since the epoch], for
            how long a frame waited in the socket before :meth:`run` read it.
    """

    def __init__(
        self,
        bus: can.BusABC,
        codec: FrameCodec,
        core: EcuCore,
        config: NodeConfig | None = None,
        clock: Callable[[], float] = time.perf_counter,
        secoc: SecOc | None = None,
        limits: SensorLimits | None = None,
        wall_clock: Callable[[], float] = time.time,
    ) -> None:
        self.bus = bus
        self.codec = codec
        self.core = core
        self.config = config or NodeConfig()
        self.clock = clock
        cfg = self.config
        self.ideal = cfg.sensors == "ideal"
        self.dt = cfg.timing.period or 1.0 / cfg.rate
        self._spin = (0.0 if not cfg.timing.event_driven else
                      receive_spin_s(1.0 / cfg.rate) if cfg.receive_spin is None
                      else cfg.receive_spin)
        self._sensors_due: float | None = None  # when the next Sensors frame should come [s]
        self._queue = CommandQueue()  # commands held for the compute delay
        self._tasks: TaskClock | None = None  # own period: started by the first call
        self._latest: tuple[dict[str, float], int, int, float] | None = None  # newest sample
        self.failsafe_c = (
            cfg.failsafe_c_demand if cfg.failsafe_c_demand is not None else core.params.c_passive
        )
        self.codec.checkers["Sensors"].timeout = cfg.watchdog
        self._id_sensors = codec.frame_id("Sensors")
        self._id_truevel = codec.frame_id("SensorsTrueVel")
        self._id_bench = codec.frame_id("BenchStatus")
        self._set_up_reception(secoc, limits or SensorLimits(), wall_clock)
        self.controller_id = CONTROLLER_IDS.get(getattr(core.law, "name", ""), _SAT8)

        self.state = "startup"
        self.faults = EcuFault.NONE  # latched for one status period (except SENSOR_TIMEOUT)
        self.failsafe_entries = 0
        self.failsafe_held_up = 0  # of those: a sensor frame came in time, we read it late
        self.held_up = 0  # runs of sensor frames read too late to be answered
        self.held_up_max_s = 0.0  # the longest a sensor frame waited in the socket [s]
        self._reading_late = False  # the last sensor frame read was one of such a run
        self.not_run = 0  # waits that ended more than NOT_RUN_S late
        self.not_run_s = 0.0  # the time they ended late, in all [s]
        self.not_run_max_s = 0.0  # the latest of them [s]
        self._entry_unexplained = False  # in failsafe, no such frame seen since the entry
        self.failsafe_exits = 0
        self.commands_sent = 0
        self.failsafe_commands = 0
        self.status_sent = 0
        self.ignored = 0
        self.core_errors = 0
        self.send_errors = 0
        self.last_sensor_counter = 0
        self.last_sensor_crc = 0
        self.sensor_frames = 0  # Sensors frames accepted (passed every check)
        # frame in -> command out [s]: the newest samples in a preallocated ring, so that a
        # long run's memory stays flat
        self._turnaround = np.zeros(_TURNAROUND_SAMPLES)
        self._turnaround_n = 0
        self._armed = False
        self._pending: tuple[dict[str, float], int, float, float, int] | None = None
        self._last_vel: dict[str, float] | None = None
        self._next_status: float | None = None
        self._next_failsafe = 0.0
        self.waiting = False  # True while run() blocks in bus.recv

    def _set_up_reception(self, secoc: SecOc | None, limits: SensorLimits,
                          wall_clock: Callable[[], float]) -> None:
        """The IDs the node consumes and sends, its kernel filter, SecOC, the sensor range."""
        self._consumed = {self._id_sensors: "Sensors", self._id_bench: "BenchStatus"}
        if self.ideal:
            self._consumed[self._id_truevel] = "SensorsTrueVel"
        self._own = {self.codec.frame_id(n): n for n in ("CurrentCommand", "EcuStatus")}
        self.kernel_filter = set_receive_filter(self.bus, [*self._consumed, *self._own])
        self._echoes = OwnEchoes() if hears_own_frames(self.bus) else None
        self.secoc = secoc
        self.limits = limits
        self.wall_clock = wall_clock
        self.rejections = Rejections()
        self.watch = SenderWatch.for_codec(self.codec, [*self._consumed.values(),
                                                        *self._own.values()],
                                           1.0 / self.config.rate)
        self.untrusted_entries = 0  # failsafe entered because a second sender was seen
        self._failsafe_untrusted = False  # the failsafe now is owed to that, not the sensors

    # ------------------------------------------------------------------ frames
    def handle(self, msg: can.Message, now: float,
               waited_s: float | None = None) -> can.Message | None:
        """Process one received frame at time ``now`` [s] that waited ``waited_s`` [s] in the
        socket (None: not known); returns the command sent, if any."""
        t_in = time.perf_counter()
        dec = self._accepted(msg, now, waited_s)
        if dec is None:
            return None
        if dec.lost:
            self.faults |= EcuFault.LOST_FRAMES
        can_id = msg.arbitration_id
        if can_id == self._id_sensors:
            self.sensor_frames += 1
            self._reading_late = False
            self._sensors_due = now - (waited_s or 0.0) + 1.0 / self.config.rate
            if self.ideal:
                if self._pending is not None:  # its SensorsTrueVel never came
                    self._answer_pending(now, missing=True)
                self._pending = (dec.values, dec.counter, now, t_in, dec.crc)
                return None
            return self._sample(dec.values, dec.counter, dec.crc, now, t_in)
        if can_id == self._id_truevel:
            self._last_vel = dec.values
            if self._pending is None:
                return None
            values, counter, _, t0, crc = self._pending
            self._pending = None
            return self._sample({**values, **dec.values}, counter, crc, now, t0)
        if can_id == self._id_bench and dec.values.get("bench_state") in _BENCH_FINISHED:
            self._armed = False  # the bench ended the run: no watchdog, no failsafe entry
        return None

    def _accepted(self, msg: can.Message, now: float, waited_s: float | None) -> Decoded | None:
        """The decoded frame if it passes every check (and moves its sequence on), else None
        (counted by kind)."""
        can_id = msg.arbitration_id
        plain = not (msg.is_extended_id or msg.is_error_frame or msg.is_remote_frame)
        name = self._consumed.get(can_id) if plain else None
        if name is None:
            self.ignored += 1
            own = self._own.get(can_id) if plain else None
            if own is None:
                self.rejections.count_foreign(msg)
                if plain and self.codec.name_of(can_id) is None:
                    self.codec.decode(msg, now)  # counted in unknown_id: not in the DBC
            elif self._echoes is None or not self._echoes.take(msg):
                self._refuse(msg, own, Reject.OWN_ID)
                self.watch.other(own, now - (waited_s or 0.0), Mark.OWN_ID)
            return None
        frame = msg
        arrived = now - (waited_s or 0.0)
        if self.secoc is not None:
            verified = self.secoc.verify(msg)
            if verified.authentic is None:
                self._refuse(msg, name, Reject(verified.status.value))
                self.watch.other(name, arrived, Mark(verified.status.value))
                return None
            frame = verified.authentic
        dec = self.codec.decode(frame, now, commit=False)
        trusted = self.watch.frame(name, arrived, dec.status, dec.counter, bytes(frame.data))
        if not dec.status.usable:
            self._refuse(msg, name, reject_of_status(dec.status))
            return None
        if not trusted:  # a second sender on the ID: in sequence and alive, never used
            self.codec.keep_in_sequence(dec, now)
            self._refuse(msg, name, Reject.UNTRUSTED)
            return None
        if name != "BenchStatus" and waited_s is not None:
            self.held_up_max_s = max(self.held_up_max_s, waited_s)
            if waited_s > self.config.max_input_age:  # its answer would come too late
                self._read_late(dec, name, now - waited_s)  # when it came, in our clock
                self._refuse(msg, name, Reject.STALE_INPUT)
                return None
        if name != "BenchStatus" and self.limits.implausible(dec.values):
            self._refuse(msg, name, Reject.IMPLAUSIBLE)
            return None
        self.codec.accept(dec)
        return dec

    def _read_late(self, dec: Decoded, name: str, arrived: float) -> None:
        """A frame that came at ``arrived`` [s, the node's clock] and waited too long in the
        socket to be answered; it stays in the E2E sequence. If it came within the watchdog
        time of the last valid one, the sensors were alive and only this node was held up: a
        Sensors frame then feeds the watchdog from its arrival (as a CAN driver's receive
        interrupt would have, whenever the application reads it), and a failsafe entry made
        before it was read is counted as the node's hold-up, not the sensors' silence."""
        if not self._reading_late:
            self._reading_late = True
            self.held_up += 1
        last = self.codec.checkers["Sensors"].last_valid_time
        in_time = last is not None and arrived - last <= self.config.watchdog
        alive = in_time and name == "Sensors" and self.state != "failsafe"
        self.codec.keep_in_sequence(dec, arrived if alive else None)
        if in_time and self._entry_unexplained:
            self._entry_unexplained = False
            self.failsafe_held_up += 1

    def _refuse(self, msg: can.Message, name: str, kind: Reject) -> None:
        self.rejections.count(msg, name, kind)
        self.faults |= _FAULT_OF.get(kind, EcuFault.UNTRUSTED_FRAME)

    def _answer_pending(self, now: float, missing: bool) -> can.Message | None:
        assert self._pending is not None
        values, counter, _, t0, crc = self._pending
        self._pending = None
        if missing:
            self.faults |= EcuFault.TRUEVEL_MISSING
        if self._last_vel is None:  # no velocities at all yet: cannot run the law
            return self._send_command(self.config.failsafe_current, self.failsafe_c, counter,
                                      crc)
        return self._sample({**values, **self._last_vel}, counter, crc, now, t0)

    def _sample(
        self, measurement: dict[str, float], counter: int, crc: int, now: float, t0: float
    ) -> can.Message | None:
        """A complete sample (its frame's counter and CRC): answered at once, or kept for the
        own-period task."""
        if self.config.timing.event_driven:
            return self._answer(measurement, counter, crc, now, t0)
        self._latest = (measurement, counter, crc, t0)
        return None

    def _answer(
        self, measurement: dict[str, float], counter: int, crc: int, now: float, t0: float
    ) -> can.Message | None:
        """A usable sensor sample: leave startup/failsafe, step the core, send the command
        (it echoes the sample's counter and CRC)."""
        self._armed = True
        self.last_sensor_counter = counter
        self.last_sensor_crc = crc
        if self.state == "failsafe":
            self.failsafe_exits += 1
            self._entry_unexplained = False
            self.core.reset()
        self.state = "normal"
        try:
            cmd = self.core.step(measurement, self.dt)
            current, c_demand = cmd.current, cmd.c_demand
        except EcuError:
            self.core_errors += 1
            self.faults |= EcuFault.DECODE_ERROR
            current, c_demand = self.config.failsafe_current, self.failsafe_c
        delay = self.config.timing.compute_delay
        if delay > 0:
            self._queue.hold(now + delay, (current, c_demand, counter, crc, t0))
            return None
        return self._send_answer(current, c_demand, counter, crc, t0)

    def _send_answer(self, current: float, c_demand: float, counter: int, crc: int,
                     t0: float) -> can.Message | None:
        msg = self._send_command(current, c_demand, counter, crc)
        if msg is not None:
            self._turnaround[self._turnaround_n % _TURNAROUND_SAMPLES] = time.perf_counter() - t0
            self._turnaround_n += 1
        return msg

    def _run_timing(self, now: float) -> None:
        """Send the held commands that are due; run the own-period task when it is due."""
        timing = self.config.timing
        if not timing.event_driven:
            if self._tasks is None:
                self._tasks = TaskClock(timing.period, now, timing.phase)
            if (self._tasks.due(now) is not None and self._latest is not None
                    and self._inputs_trusted()):
                measurement, counter, crc, t0 = self._latest
                self._answer(measurement, counter, crc, now, t0)
        for current, c_demand, counter, crc, t0 in self._queue.due(now):
            self._send_answer(current, c_demand, counter, crc, t0)

    def _send_command(self, current: float, c_demand: float, counter: int,
                      crc: int) -> can.Message | None:
        values = {
            "current": current,
            "c_demand": c_demand,
            "sensor_counter": counter,
            "sensor_crc": crc,
            "ecu_state": ECU_STATES[self.state],
            "sensors_ideal": int(self.ideal),
        }
        try:
            msg = self.codec.encode("CurrentCommand", values)
        except SignalRangeError:
            self.faults |= EcuFault.DECODE_ERROR
            values["current"], values["c_demand"] = self.config.failsafe_current, self.failsafe_c
            msg = self.codec.encode("CurrentCommand", values, strict=False)
        if not self._send(msg):
            return None
        self.commands_sent += 1
        return msg

    def _send(self, msg: can.Message) -> bool:
        if self.secoc is not None:
            msg = self.secoc.secure(msg)
        try:
            self.bus.send(msg)
        except can.CanError:
            self.send_errors += 1
            return False
        if self._echoes is not None:
            self._echoes.sent(msg)
        return True

    # -------------------------------------------------------------- supervision
    def poll(self, now: float) -> None:
        """Watchdog, failsafe commands, pending ideal pairs and the 10 Hz status, at ``now``."""
        cfg = self.config
        if self._pending is not None and now - self._pending[2] > 0.5 * self.dt:
            self._answer_pending(now, missing=True)
        if not cfg.timing.ideal:
            self._run_timing(now)
        distrust = self._armed and not self._inputs_trusted()
        if distrust or (self._armed and self.codec.poll("Sensors", now) is E2EStatus.STALE):
            self._failsafe(now, distrust)
        if self._next_status is None:
            self._next_status = now
        if now >= self._next_status:
            self.send_status()
            self._next_status += cfg.status_period
            if self._next_status <= now:  # fell behind: no burst of catch-up frames
                self._next_status = now + cfg.status_period

    def _inputs_trusted(self) -> bool:
        """False while a second sender is seen on Sensors (or SensorsTrueVel)."""
        return self.watch.trusted("Sensors") and (not self.ideal
                                                  or self.watch.trusted("SensorsTrueVel"))

    def _failsafe(self, now: float, distrust: bool) -> None:
        """In failsafe at ``now``: entered (the sensors silent, or a second sender on them:
        ``distrust``, counted apart), and its command every ``failsafe_period``."""
        cfg = self.config
        if self.state != "failsafe":
            self.state = "failsafe"
            self._failsafe_untrusted = distrust
            if distrust:
                self.untrusted_entries += 1
            else:
                self.failsafe_entries += 1
                self._entry_unexplained = True  # a late frame read next may still tell
            self._next_failsafe = now
        if now >= self._next_failsafe:
            if self._send_command(
                cfg.failsafe_current, self.failsafe_c, self.last_sensor_counter,
                self.last_sensor_crc
            ):
                self.failsafe_commands += 1
            self._next_failsafe += cfg.failsafe_period
            if self._next_failsafe <= now:
                self._next_failsafe = now + cfg.failsafe_period

    def next_deadline(self, now: float) -> float:
        """Seconds from ``now`` until :meth:`poll` has something to do (for a recv timeout)."""
        deadlines = [self._next_status if self._next_status is not None else now]
        if self.state == "failsafe":
            deadlines.append(self._next_failsafe)
        elif self._armed:
            last = self.codec.checkers["Sensors"].last_valid_time
            if last is not None:
                deadlines.append(last + self.config.watchdog + 1e-4)
        if self._pending is not None:
            deadlines.append(self._pending[2] + 0.5 * self.dt + 1e-5)
        release = self._queue.next_release()
        if release is not None:
            deadlines.append(release)
        if self._tasks is not None:
            deadlines.append(self._tasks.next_time())
        return max(0.0, min(deadlines) - now)

    def fault_code(self) -> int:
        """The fault bits to report now."""
        faults = self.faults
        if self.state == "failsafe" and not self._failsafe_untrusted:
            faults |= EcuFault.SENSOR_TIMEOUT
        if self.watch.untrusted_any():
            faults |= EcuFault.UNTRUSTED_FRAME
        return int(faults)

    def send_status(self) -> can.Message | None:
        """Send one EcuStatus frame now (and clear the latched fault bits)."""
        e2e = self._e2e_counts()
        values = {
            "ecu_state": ECU_STATES[self.state],
            "sensors_ideal": int(self.ideal),
            "controller_id": self.controller_id,
            "fault_codes": self.fault_code(),
            "crc_errors": min(e2e["wrong_crc"], _SAT8),
            "lost_frames": min(e2e["lost_frames"], _SAT8),
            "repeated_frames": min(e2e["repeated"], _SAT8),
            "failsafe_entries": min(self.failsafe_entries, _SAT8),
        }
        msg = self.codec.encode("EcuStatus", values)
        self.faults = EcuFault.NONE
        if not self._send(msg):
            return None
        self.status_sent += 1
        return msg

    def _e2e_counts(self) -> dict[str, int]:
        names = ["Sensors", "SensorsTrueVel"] if self.ideal else ["Sensors"]
        out = {"rx": 0, "wrong_crc": 0, "wrong_length": 0, "wrong_sequence": 0, "lost_frames": 0,
               "repeated": 0, "stale": 0}
        for name in names:
            counts = self.codec.checkers[name].counts
            for key in out:
                out[key] += counts[key]
        return out

    # -------------------------------------------------------------------- loop
    def run(self, should_stop: Callable[[], bool], max_wait: float = 0.05) -> None:
        """Receive and answer frames until ``should_stop()`` is true (checked at least every
        ``max_wait`` seconds)."""
        clock = self.clock
        watch_step = 0.25 * self.config.watchdog  # a pause shows as a wait that ends late
        while not should_stop():
            now = clock()
            timeout = min(max_wait, self.next_deadline(now), watch_step)
            msg = self._next_frame(timeout, now)
            after = clock()
            self._ended_late(after - now - timeout)
            self._read_before_watchdog(msg, after)
            self.poll(after)

    def _ended_late(self, late: float) -> None:
        """The wait just over ended ``late`` [s] after it was due. Past ``NOT_RUN_S`` the node
        was not run meanwhile: counted, and the watchdog does not count that span (the
        sensors may have been as paused as this node; :meth:`E2EChecker.not_run`)."""
        if late <= NOT_RUN_S:
            return
        self.not_run += 1
        self.not_run_s += late
        self.not_run_max_s = max(self.not_run_max_s, late)
        if self._armed and self.state != "failsafe":
            self.codec.checkers["Sensors"].not_run(late)

    def _read_before_watchdog(self, msg: can.Message | None, now: float) -> None:
        """Handle ``msg`` (None: no frame came); then, while the watchdog would enter
        failsafe at ``now`` [s], read what else waits in the socket first (at most
        ``_READ_BEFORE_WATCHDOG`` frames): a sensor frame that came in time is no sensor
        timeout, however late this node reads it."""
        for _ in range(_READ_BEFORE_WATCHDOG):
            if msg is not None:
                waited = self.wall_clock() - msg.timestamp if msg.timestamp > 0 else None
                self.handle(msg, now, waited)
            if not self._watchdog_due(now):
                return
            msg = self._receive(0.0)
            if msg is None:
                return

    def _next_frame(self, timeout: float, now: float) -> can.Message | None:
        """One frame within ``timeout`` [s] from ``now`` [s], or None: blocked in the bus
        until shortly before a frame is due (the next Sensors frame, or at once the
        SensorsTrueVel of one), polled around that time (so that the sender need not wake
        this process: :func:`ecu.timing.receive_spin_s`), blocked again after. All of it
        counts as waiting (a signal handler may end it, see ecu.cli)."""
        was, self.waiting = self.waiting, True
        try:
            return self._wait_and_poll(timeout, now)
        finally:
            self.waiting = was

    def _wait_and_poll(self, timeout: float, now: float) -> can.Message | None:
        spin = self._spin
        due = now if self._pending is not None else self._sensors_due
        if due is None or spin <= 0 or due - spin > now + timeout or now > due + spin:
            return self._receive(timeout)
        end = now + timeout
        if now < due - spin:
            msg = self._receive(due - spin - now)
            if msg is not None:
                return msg
        clock = self.clock
        poll_end = min(due + spin, end)
        while True:
            msg = self._receive(0.0)
            if msg is not None:
                return msg
            t = clock()
            if t >= poll_end:
                return self._receive(end - t) if t < end else None

    def _receive(self, timeout: float) -> can.Message | None:
        """One frame from the bus within ``timeout`` [s], or None (an undecodable datagram is
        counted and gives None)."""
        was, self.waiting = self.waiting, True  # a signal handler may end the wait (ecu.cli)
        try:
            return self.bus.recv(timeout=timeout)
        except can.CanOperationError:  # a datagram that is no frame: counted, never fatal
            self.rejections.count_undecodable()
            return None
        finally:
            self.waiting = was

    def _watchdog_due(self, now: float) -> bool:
        """True when the watchdog would enter failsafe at ``now`` [s]."""
        return (self._armed and self.state != "failsafe"
                and self.codec.checkers["Sensors"].overdue(now))

    def shutdown(self) -> None:
        """Send a last EcuStatus."""
        self.send_status()

    @property
    def turnaround(self) -> np.ndarray:
        """The newest turnaround samples [s] (up to the ring's size)."""
        return self._turnaround[: min(self._turnaround_n, _TURNAROUND_SAMPLES)]

    @property
    def receive_spin(self) -> float:
        """How long the node polls the bus around each expected Sensors frame [s] (0:
        it always blocks)."""
        return self._spin

    def summary(self) -> dict[str, Any]:
        """Counts and timing of the run (JSON-ready)."""
        ta = self.turnaround
        e2e = self._e2e_counts()
        return {
            "controller": getattr(self.core.law, "name", "?"),
            "sensors": self.config.sensors,
            "state": self.state,
            "sensor_frames": self.sensor_frames,
            "sensor_frames_received": e2e["rx"],
            "commands": self.commands_sent,
            "failsafe_commands": self.failsafe_commands,
            "status_frames": self.status_sent,
            "ignored_frames": self.ignored,
            "e2e": {
                "wrong_crc": e2e["wrong_crc"],
                "wrong_length": e2e["wrong_length"],
                "wrong_sequence": e2e["wrong_sequence"],
                "lost_frames": e2e["lost_frames"],
                "repeated": e2e["repeated"],
                "stale": e2e["stale"],
            },
            "failsafe_entries": self.failsafe_entries,
            "untrusted_entries": self.untrusted_entries,
            "burst_max": self.watch.burst_max(),
            "intrusion": self.watch.report(self.clock(), self._id_of(),
                                           self.wall_clock() - self.clock()),
            "failsafe_entries_held_up": self.failsafe_held_up,
            "held_up": self.held_up,
            "not_run": {"count": self.not_run, "total_ms": round(1e3 * self.not_run_s, 3),
                        "max_ms": round(1e3 * self.not_run_max_s, 3)},
            "held_up_max_ms": round(1e3 * self.held_up_max_s, 3),
            "failsafe_exits": self.failsafe_exits,
            "core_errors": self.core_errors,
            "send_errors": self.send_errors,
            "turnaround_ms": {
                "n": int(ta.size),
                "median": 1e3 * float(np.median(ta)) if ta.size else None,
                "p99": 1e3 * float(np.percentile(ta, 99)) if ta.size else None,
                "max": 1e3 * float(ta.max()) if ta.size else None,
            },
            "counters": self.codec.counters,
            "rejected": self.rejections.as_dict(),
            "kernel_filter": self.kernel_filter,
            "secoc": None if self.secoc is None else dict(self.secoc.counts),
            "parameters": self.core.parameters(),
            "timing": {"compute_delay_s": self.config.timing.compute_delay,
                       "period_s": self.config.timing.period,
                       "skipped_tasks": self._tasks.skipped if self._tasks else 0},
        }

    def _id_of(self) -> dict[str, int]:
        return {n: i for i, n in (*self._consumed.items(), *self._own.items())}

    def summary_line(self) -> str:
        """One line for the console."""
        s = self.summary()
        med = s["turnaround_ms"]["median"]
        return (
            f"ecu-run: {s['sensor_frames']} sensor frames, {s['commands']} commands, "
            f"E2E crc={s['e2e']['wrong_crc']} lost={s['e2e']['lost_frames']} "
            f"repeated={s['e2e']['repeated']} stale={s['e2e']['stale']}, "
            f"failsafe entries={s['failsafe_entries']} exits={s['failsafe_exits']}, "
            f"turnaround median={'-' if med is None else f'{med:.3f} ms'}"
        )
