"""The bench's side of the CAN bus: it sends the sensor frames and holds the newest valid
command (sample and hold). A watchdog (simulated time) commands the failsafe when no valid
command arrived for ``watchdog_s``; frame faults, when planned, bend the traffic here.

Receiving (docs/hil.md, "Receiving"): a tick reads at most ``drain_frames`` frames and spends
at most ``drain_s`` of wall clock on them (what is left waits in the socket, or the kernel
drops it when the socket is full: both counted), so a flood cannot hold the tick. Frames of
IDs the bench does not consume are counted per ID and dropped (on SocketCAN the kernel does
not even deliver them); frames others send on the bench's own IDs are logged and counted;
commands pass SecOC (when on), E2E, the answer echo and the plant's range before they are
held, and each refusal is counted by kind and logged beside the trace.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import can
import numpy as np

from can_protocol import ECU_STATES, EcuFault, FrameCodec
from can_protocol.codec import Decoded
from can_protocol.intrusion import Mark, SenderWatch
from can_protocol.reception import OwnEchoes, Reject, Rejections, reject_of_status
from can_protocol.signals import SENSOR_SIGNALS, TRUE_VEL_SIGNALS
from can_protocol.transport import hears_own_frames, set_receive_filter
from hil.ecu_link.command import ActuatorCommand, BenchWatchdog
from hil.ecu_link.command_checks import Echo, ReceptionPolicy, SensorHistory
from hil.ecu_link.ecu_refusals import EcuRefusals
from hil.ecu_link.fault_injection import FaultPlan, FrameFaults, frame_faults
from hil.errors import EcuProcessError
from hil.record.trace import TraceRecorder

_UNREADABLE = object()  # what _recv returns for a datagram python-can could not unpack
_ECHO_REJECTS = {Echo.LATE: Reject.LATE_ANSWER, Echo.UNKNOWN: Reject.ECHO_UNKNOWN}
_FAILSAFE = ECU_STATES["failsafe"]
_COMMAND = "CurrentCommand"
#: A forged Sensors frame on the bench's own ID makes the ECU's answers suspect (without
#: SecOC: with it the ECU refuses the forgery itself).
_LINKED = {"Sensors": (_COMMAND,), "SensorsTrueVel": (_COMMAND,)}
#: A sensor value below this share of its limit is accepted whatever the frame's rounding.
_NEAR = 0.999


@dataclass
class BusLinkStats:
    """What the bench's CAN side counted."""

    frames_sent: int = 0
    frames_received: int = 0
    commands_accepted: int = 0  # command frames that passed every check and are held
    commands_used: int = 0
    watchdog_trips: int = 0
    failsafe_ticks: int = 0
    # sensor frame sent -> its command received [s], preallocated (mlockall: no growth)
    turnaround_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    turnaround_n: int = 0
    ecu_status: dict | None = None
    failsafe_events: list[tuple[float, str]] = field(default_factory=list)  # (t [s], what)
    drain_budget_hits: int = 0  # reads that the frame or time budget ended, not an empty socket
    drain_max_frames: int = 0  # most frames one read took
    ecu_failsafe_commands: int = 0  # the ECU's own failsafe commands: no answers, not applied
    kernel_filter: bool = False  # the kernel passes only the bench's IDs (SocketCAN)
    own_echoes: int = 0  # the bench's own frames handed back by the bus (UDP multicast)
    answers_repeated: int = 0  # accepted commands answering a frame answered already
    untrusted_ticks: int = 0  # ticks on the failsafe because a second sender was seen


class BusLink:
    """The bench's side of the CAN bus: sends sensor frames, holds the newest command."""

    def __init__(self, bus: can.BusABC, codec: FrameCodec, trace: TraceRecorder | None,
                 ideal_sensors: bool, failsafe_current: float, failsafe_c: float,
                 watchdog_s: float = 0.02, faults: FaultPlan | None = None,
                 capacity: int = 100_000, policy: ReceptionPolicy | None = None):
        self.bus = bus
        self.codec = codec
        self.trace = trace
        self.ideal_sensors = ideal_sensors
        self.failsafe = ActuatorCommand(failsafe_current, failsafe_c, float("inf"), True)
        self.watchdog_s = watchdog_s
        self.policy = policy or ReceptionPolicy()
        self.stats = BusLinkStats(turnaround_s=np.zeros(capacity))
        self.watchdog = BenchWatchdog(watchdog_s, self.failsafe, self.stats)
        #: the Sensors frames sent that the ECU refuses as implausible (it answers none)
        self.refusals = EcuRefusals()
        self.rejections = Rejections(trace.reject if trace is not None else None)
        self._consumed = {codec.frame_id(n): n for n in ("CurrentCommand", "EcuStatus")}
        self._own = {codec.frame_id(n): n for n in ("Sensors", "SensorsTrueVel", "BenchStatus")}
        self.stats.kernel_filter = set_receive_filter(bus, [*self._consumed, *self._own])
        self._echoes = OwnEchoes() if hears_own_frames(bus) else None
        # the commands' sequence is alive while the watchdog holds: E2E follows a new one
        # (a restarted ECU) only after a silence longer than that (at 100 Hz the DBC's
        # 20 ms are two cycles, and a slow guest's gaps let a burst pass for a restart)
        cmd = codec.checkers[_COMMAND]
        cmd.timeout = max(cmd.timeout, watchdog_s)
        self.watch = SenderWatch.for_codec(codec, [*self._consumed.values(),
                                                   *self._own.values()],
                                           self.policy.cycle_s,
                                           _LINKED if self.policy.secoc is None else {})
        self._distrusting = False
        self._history = SensorHistory(self.policy.echo_window)
        self._held: ActuatorCommand | None = None
        self._held_rx_ns = 0
        self._fresh = False
        self._gave_up = False  # a wait for an answer timed out; no waiting until one comes
        self.faults = faults or FaultPlan()
        self.tx_faults, self.rx_faults = frame_faults(self.faults)
        self._frozen: dict[str, float] | None = None

    # -- sending ---------------------------------------------------------------------------
    def send(self, outputs: Mapping[str, float], t: float) -> None:
        outputs = self._maybe_frozen(outputs, t)
        # a value beyond the DBC's range is saturated and counted (codec.saturated)
        values = {n: outputs[n] for n in SENSOR_SIGNALS}
        msg = self.codec.encode("Sensors", values, strict=False)
        self._history.sent(self.codec.counter_of(msg), self.codec.crc_of(msg), time.time())
        refused = self._refused("Sensors", values, msg, t)
        if not self._transmit(msg) or refused:
            # the bench's own fault injection dropped or corrupted it, or the ECU refuses it
            # as implausible: no answer will come, and a late tick must not wait for one
            self._history.stop_awaiting()
        if self.ideal_sensors:
            vel = {n: outputs[n] for n in TRUE_VEL_SIGNALS}
            msg = self.codec.encode("SensorsTrueVel", vel, strict=False)
            self._refused("SensorsTrueVel", vel, msg, t)
            self._transmit(msg)

    def _refused(self, frame: str, values: Mapping[str, float], msg: can.Message,
                 t: float) -> bool:
        """Whether the ECU refuses ``msg`` (``values`` as ``frame``) as implausible; counted in
        :attr:`refusals` from the values as the frame carries them."""
        limits = self.refusals.limits
        if all(abs(v) < _NEAR * limits.limit(n) for n, v in values.items()):
            return False  # far inside the range (a NaN is not, and is decoded)
        return self.refusals.refused(frame, self.codec.decode_payload(frame, msg.data), t)

    def _maybe_frozen(self, outputs: Mapping[str, float], t: float) -> Mapping[str, float]:
        """Fault injection: from ``freeze_sensors_at`` on, keep sending the same values."""
        at = self.faults.freeze_sensors_at
        if at is None or t < at:
            return outputs
        until = self.faults.freeze_for
        if until is not None and t >= at + until:
            self._frozen = None
            return outputs
        if self._frozen is None:
            self._frozen = dict(outputs)
        return self._frozen

    def _transmit(self, msg: can.Message) -> bool:
        """Send ``msg`` through the frame faults; False when they dropped or corrupted it."""
        msg.timestamp = time.time()
        if self.policy.secoc is not None:
            msg = self.policy.secoc.secure(msg)
        if self.tx_faults is None:
            self._put(msg)
            return True
        for m in self.tx_faults.release(msg.timestamp):
            self._put(m)
        harmed = _harmed(self.tx_faults)
        for m in self.tx_faults.process(msg, msg.timestamp):
            self._put(m)
        return _harmed(self.tx_faults) == harmed

    def _put(self, msg: can.Message) -> None:
        self.bus.send(msg)
        self.stats.frames_sent += 1
        if self._echoes is not None:
            self._echoes.sent(msg)
        if self.trace is not None:
            self.trace.write(msg, rx=False)

    def send_status(self, values: Mapping[str, float]) -> None:
        """Send the 10 Hz bench heartbeat (its ``untrusted_sender`` flag: a second sender
        seen on an ID the bench receives, while the conflict lasts)."""
        self._transmit(self.codec.encode(
            "BenchStatus", {"untrusted_sender": int(self.watch.untrusted_any()), **values}))

    @property
    def command_errors(self) -> int:
        """CurrentCommand frames refused so far, any reason (the heartbeat's
        ``cmd_e2e_errors``)."""
        return self.rejections.total("CurrentCommand")

    # -- receiving -------------------------------------------------------------------------
    def _recv(self, timeout: float) -> can.Message | object | None:
        """One frame, None, or ``_UNREADABLE``; an empty socket tells the trace that every
        frame received before this read is in it (it writes them in time order). A frame
        keeps the receive time the interface gave it (the kernel's on SocketCAN and UDP
        multicast), else gets the time it was read, each frame its own."""
        before = time.time()
        try:
            msg = self.bus.recv(timeout)
        except can.CanOperationError:  # a datagram that is no frame: counted, never fatal
            self.rejections.count_undecodable()
            return _UNREADABLE
        if msg is None:
            if self.trace is not None:
                self.trace.settle(before)
        elif not msg.timestamp:  # an interface that stamps nothing: the time it was read
            msg.timestamp = time.time()
        return msg

    def _receive(self, msg: can.Message) -> None:
        """Sort one frame read from the bus: foreign, our own, or one we consume."""
        can_id = msg.arbitration_id
        plain = not (msg.is_extended_id or msg.is_error_frame or msg.is_remote_frame)
        name = self._consumed.get(can_id) if plain else None
        if name is None:
            own = self._own.get(can_id) if plain else None
            if own is not None and self._echoes is not None and self._echoes.take(msg):
                self.stats.own_echoes += 1
                return
            self.stats.frames_received += 1
            if own is None:
                self.rejections.count_foreign(msg)
                if plain and self.codec.name_of(can_id) is None:
                    self.codec.decode(msg)  # counted in e2e.unknown_id: no such ID in the DBC
            else:
                self._trace_rx(msg)
                self.rejections.count(msg, own, Reject.OWN_ID)
                self.watch.other(own, msg.timestamp, Mark.OWN_ID)
            return
        self.stats.frames_received += 1
        self._trace_rx(msg)
        if self.rx_faults is None:
            self._handle(msg, name)
            return
        harmed = _harmed(self.rx_faults)
        for m in self.rx_faults.process(msg, time.time()):
            self._handle(m, name)
        if name == "CurrentCommand" and _harmed(self.rx_faults) != harmed:
            self._history.stop_awaiting()  # the answer was dropped or corrupted: no wait

    def _trace_rx(self, msg: can.Message) -> None:
        if self.trace is not None:
            self.trace.write(msg, rx=True)

    def _handle(self, msg: can.Message, name: str) -> None:
        """SecOC, E2E, then the command's own checks; only a frame that passes all is used."""
        frame = msg
        secoc = self.policy.secoc
        if secoc is not None:
            verified = secoc.verify(msg)
            if verified.authentic is None:
                self.rejections.count(msg, name, Reject(verified.status.value))
                self.watch.other(name, msg.timestamp, Mark(verified.status.value))
                return
            frame = verified.authentic
        dec = self.codec.decode(frame, commit=False)
        trusted = self.watch.frame(name, msg.timestamp, dec.status, dec.counter,
                                   bytes(frame.data))
        if not dec.status.usable:
            self.rejections.count(msg, name, reject_of_status(dec.status))
        elif not trusted:
            self._untrusted(dec, msg, name)
        elif name == "CurrentCommand":
            self._take_command(dec, msg)
        else:
            self.codec.accept(dec)
            self.stats.ecu_status = dict(dec.values)

    def _untrusted(self, dec: Decoded, msg: can.Message, name: str) -> None:
        """A frame that passed E2E on an ID in conflict: it keeps the sequence, a command
        that answers a Sensors frame ends the wait for an answer (the ECU is alive), and
        nothing of it is used. The sequence stays alive from its arrival: E2E must not take
        the other sender's sequence for a restart meanwhile."""
        self.codec.keep_in_sequence(dec, msg.timestamp)
        if name == _COMMAND:
            counter, crc = int(dec.values["sensor_counter"]), int(dec.values["sensor_crc"])
            if self._history.match(counter, crc, msg.timestamp)[0] in (Echo.PENDING,
                                                                       Echo.AGAIN):
                self._history.answer(counter, crc)
        self.rejections.count(msg, name, Reject.UNTRUSTED)

    def _take_command(self, dec: Decoded, msg: can.Message) -> None:
        v = dec.values
        current, c_demand = float(v["current"]), float(v["c_demand"])
        if not self.policy.limits.plausible(current, c_demand):
            self.rejections.count(msg, "CurrentCommand", Reject.IMPLAUSIBLE)
            return
        if v["ecu_state"] == _FAILSAFE:  # the ECU's own failsafe command, whatever it echoes
            self.codec.accept(dec)  # (its last answered frame): in sequence, but no answer;
            self.stats.ecu_failsafe_commands += 1  # the bench's watchdog does the same
            return
        counter, crc = int(v["sensor_counter"]), int(v["sensor_crc"])
        echo, sent = self._history.match(counter, crc, msg.timestamp)
        if echo is Echo.LATE:
            self._gave_up = False  # the ECU is alive, only behind: a late tick waits for it
        if echo in _ECHO_REJECTS:
            if echo is Echo.LATE:  # the ECU's answer to a frame we sent, only too late
                self.codec.keep_in_sequence(dec)
            self.rejections.count(msg, "CurrentCommand", _ECHO_REJECTS[echo])
            return
        self.codec.accept(dec)
        self._history.answer(counter, crc)
        self.stats.commands_accepted += 1
        if echo is Echo.AGAIN:
            self.stats.answers_repeated += 1
            sent = None  # the turnaround is the first answer's
        self._held = ActuatorCommand(current, c_demand)
        self._held_rx_ns = time.perf_counter_ns()
        self._fresh = True
        self._gave_up = False
        st = self.stats  # turnaround: the bus's receive timestamp minus our send time
        if sent is not None and st.turnaround_n < st.turnaround_s.size:
            st.turnaround_s[st.turnaround_n] = msg.timestamp - sent
            st.turnaround_n += 1

    def receive(self) -> None:
        """Read what is waiting, within the tick's budget of frames and wall clock, and apply
        nothing: the newest valid command is held for the next :meth:`command`."""
        budget, floor = self.policy.drain_frames, self.policy.drain_floor
        deadline = time.perf_counter_ns() + int(self.policy.drain_s * 1e9)
        n = 0
        emptied = False
        while n < budget:
            msg = self._recv(0.0)
            if msg is None:
                emptied = True
                break
            n += 1
            if msg is not _UNREADABLE:
                self._receive(msg)
            if n >= floor and time.perf_counter_ns() >= deadline:
                break
        if not emptied:
            self.stats.drain_budget_hits += 1
        self.stats.drain_max_frames = max(self.stats.drain_max_frames, n)
        if self.rx_faults is not None:
            for m in self.rx_faults.release(time.time()):
                self._handle(m, self._consumed[m.arbitration_id])

    def start(self, outputs: Mapping[str, float], t: float, timeout_s: float = 15.0,
              waiting_note: Callable[[], None] | None = None) -> None:
        """Send the initial sensor frame until the ECU answers (it proves the ECU is up), or
        until its status says it refuses that frame as implausible (the run then starts on
        the failsafe, as an offline run of the same plant does, until the ECU answers)."""
        deadline = time.monotonic() + timeout_s
        next_note = time.monotonic() + 2.0
        while time.monotonic() < deadline:
            self.send(outputs, t)
            end = time.monotonic() + 0.05
            while time.monotonic() < end:
                msg = self._recv(0.01)
                if msg is not None and msg is not _UNREADABLE:
                    self._receive(msg)
                if self._held is not None:
                    self.watchdog.last_valid_t = t
                    self.stats.turnaround_n = 0
                    return
                if self.refusals.frames and self._ecu_faults() & EcuFault.IMPLAUSIBLE:
                    self.watchdog.last_valid_t = t
                    return
            if waiting_note is not None and time.monotonic() > next_note:
                waiting_note()
                next_note = time.monotonic() + 2.0
        raise EcuProcessError(self._no_answer(timeout_s))

    def _ecu_faults(self) -> EcuFault:
        """The fault bits of the last EcuStatus frame (none yet: no bits)."""
        return EcuFault(int((self.stats.ecu_status or {}).get("fault_codes", 0)))

    def _no_answer(self, timeout_s: float) -> str:
        """Why the ECU gave no first answer: silent, or up (its status frames came) and
        refusing the frames, with its fault bits."""
        if self.stats.ecu_status is None:
            return (f"no answer from the ECU within {timeout_s:.0f} s on the bus; is ecu-run "
                    "started on the same interface and channel?")
        faults = self._ecu_faults()
        said = "|".join(f.name for f in EcuFault if f and f in faults) or "none"
        refused = self.rejections.as_dict().get("by_message") or {}
        return (f"the ECU is up (its EcuStatus frames come) but answered none of the Sensors "
                f"frames sent for {timeout_s:.0f} s; its fault bits: {said}"
                + (f"; the bench refused of its frames: {refused}" if refused else ""))

    def wait_for_answer(self, timeout_s: float, lag: int = 0) -> bool:
        """Block until the ECU is at most ``lag`` Sensors frames behind (0: the last one is
        answered), at most ``timeout_s`` [s] of wall clock and the read budget of frames;
        True if it is. Used by a late tick, so that a stall of the platform does not make the
        bench race ahead of the ECU (see docs/hil.md, "catch-up"); a flood ends the wait like
        a silent ECU does."""
        if self._gave_up:  # the ECU did not answer last time: do not stall every tick
            self.receive()
            if self._gave_up:
                return False
        deadline = time.monotonic() + timeout_s
        n = 0
        while self._history.behind > lag:
            remaining = deadline - time.monotonic()
            if remaining <= 0 or n >= self.policy.drain_frames:
                self._gave_up = True
                return False
            msg = self._recv(remaining)
            if msg is None:
                continue
            n += 1
            if msg is not _UNREADABLE:
                self._receive(msg)
        return True

    def command(self, t: float) -> ActuatorCommand:
        """The newest valid command (sample and hold), or the failsafe after the watchdog or
        while a second sender is seen on the commands' ID (then the held command is
        dropped: it may be the other sender's)."""
        self.receive()
        if not self.watch.trusted(_COMMAND):
            return self._distrusted(t)
        if self._distrusting:
            self._distrusting = False
            self.watchdog.event(t, "trusted again: failsafe left")
        fresh, self._fresh = self._fresh, False  # a valid command came (drained or awaited)
        cmd = self.watchdog.command(t, fresh, self._held)
        if cmd is self.failsafe:
            return cmd
        self.stats.commands_used += 1
        cmd.age_s = (time.perf_counter_ns() - self._held_rx_ns) * 1e-9
        return cmd

    def _distrusted(self, t: float) -> ActuatorCommand:
        """The failsafe of a tick while the commands' ID is in conflict: the watchdog does
        not count it (the ECU was not silent)."""
        if not self._distrusting:
            self._distrusting = True
            self.watchdog.event(t, "another sender on CurrentCommand: failsafe")
        self._held, self._fresh = None, False
        self.watchdog.last_valid_t = t
        self.stats.untrusted_ticks += 1
        return self.failsafe

    def read_backlog(self, max_s: float = 0.5, max_frames: int = 100_000) -> int:
        """After the last tick: read what still waits in the socket (the trace and the
        counts get it; nothing is applied any more), at most ``max_s`` [s] and
        ``max_frames``; how many frames."""
        deadline = time.monotonic() + max_s
        n = 0
        while n < max_frames and time.monotonic() < deadline:
            msg = self._recv(0.0)
            if msg is None:
                break
            n += 1
            if msg is not _UNREADABLE:
                self._receive(msg)
        return n

    def close(self) -> None:
        pass


def _harmed(faults: FrameFaults) -> int:
    """Frames the injector dropped or corrupted so far."""
    return faults.counts["dropped"] + faults.counts["corrupted"]
