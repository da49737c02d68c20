"""Links that need no bus: the ECU's own code called in the bench's process (offline mode),
and a constant command (the passive baseline needs no ECU)."""

from __future__ import annotations

import dataclasses
from collections.abc import Collection, Mapping

from can_protocol import FrameCodec
from can_protocol.signals import SENSOR_SIGNALS, TRUE_VEL_SIGNALS
from ecu.timing import CommandQueue, EcuTiming, TaskClock
from hil.ecu_link.command import ActuatorCommand, BenchWatchdog
from hil.ecu_link.ecu_refusals import EcuRefusals

#: The signals of the CurrentCommand frame that the plant applies.
APPLIED_SIGNALS = frozenset({"current", "c_demand"})


@dataclasses.dataclass(frozen=True)
class LinkParams:
    """What a link computes with: the ECU's compute delay [s]; with its own period, the task
    clock's (period [s], origin [s]) once the link started (else None); the largest
    magnitude the ECU accepts of each value it reads (its unit; ecu.plausibility)."""

    compute_delay: float
    tasks: tuple[float, float] | None
    limits: Mapping[str, float]


@dataclasses.dataclass
class LinkState:
    """What a link remembers between ticks: the command the plant applies, the commands
    computed and not yet released ((release time [s], command), oldest first), the index of
    the next own-period task (None: event-driven, or not started), the newest sample the
    ECU has (own period; None before the first), the time [s] a command last came (the
    bench's watchdog) and the last true velocities the ECU accepted (None: none yet)."""

    applied: ActuatorCommand
    pending: list[tuple[float, ActuatorCommand]]
    next_task: int | None = None
    latest: dict[str, float] | None = None
    last_valid: float = 0.0
    last_vel: dict[str, float] | None = None


class FrameScaling:
    """The DBC's scaling of every frame without a bus: values quantized as encoding them into
    a frame's payload and decoding it again would (:meth:`FrameCodec.quantize`), so that the
    offline ECU sees (and the plant gets) exactly the numbers of a real-time run; values
    beyond a signal's range saturate and are counted (``codec.saturated``), as on the bus."""

    def __init__(self, codec: FrameCodec):
        self.codec = codec

    def through(self, frame: str, values: Mapping[str, float],
                signals: Collection[str] | None = None) -> dict[str, float]:
        """``values`` as the receiver of ``frame`` reads them (a signal absent from
        ``values`` is sent as 0); only ``signals`` of the frame (None: all)."""
        return self.codec.quantize(frame, values, strict=False, fill=0, signals=signals)


class InProcessLink:
    """The ECU's own code called in the bench's process (offline mode).

    ``scaling`` passes every frame through the DBC (default in offline runs; None: plain
    floats). ``timing`` is the ECU's (:mod:`ecu.timing`) in simulated time: the outputs of
    time t leave during the tick that starts at t - h (the bench computes one step ahead, as
    in real time), and the plant applies a command from the first tick that starts at or
    after the command left the ECU.
    """

    def __init__(self, core: object, dt: float, ideal_sensors: bool,
                 scaling: FrameScaling | None = None, timing: EcuTiming | None = None,
                 watchdog: BenchWatchdog | None = None):
        self.core = core
        self.dt = dt
        self.names = SENSOR_SIGNALS + (TRUE_VEL_SIGNALS if ideal_sensors else ())
        #: the Sensors frame alone carries exactly what the ECU reads, in its order
        self._frame_is_names = scaling is not None and not ideal_sensors and (
            scaling.codec.layout("Sensors").signal_names == self.names)
        self.ideal_sensors = ideal_sensors
        self.scaling = scaling
        self.timing = timing or EcuTiming()
        self._queue = CommandQueue()
        self._tasks: TaskClock | None = None  # own period: its clock starts with the link
        self._latest: dict[str, float] | None = None
        self._cmd = ActuatorCommand(0.0, 0.0)
        self.stats: dict = {}
        #: the frames the ECU refuses as implausible (it computes nothing for them)
        self.refusals = EcuRefusals()
        #: the bench's watchdog over the ECU's commands, as BusLink keeps it
        self.watchdog = watchdog or BenchWatchdog()
        self._last_vel: dict[str, float] | None = None  # the last true velocities accepted

    def start(self, outputs: Mapping[str, float], t: float) -> None:
        if not self.timing.event_driven:
            self._tasks = TaskClock(self.timing.period, t, self.timing.phase)
        self.watchdog.last_valid_t = t
        self.send(outputs, t)

    def _run_tasks(self, until: float) -> None:
        """The own-period tasks due by ``until`` [s], each on the newest sample then."""
        if self._tasks is None or self._latest is None:
            return
        while (tau := self._tasks.next_time()) <= until:
            self._tasks.j += 1
            self._compute(self._latest, tau, self.timing.period)

    def command(self, t: float) -> ActuatorCommand:
        self._run_tasks(t)
        fresh = False
        for cmd in self._queue.due(t):
            self._cmd = cmd
            fresh = True
        return self.watchdog.command(t, fresh, self._cmd)

    def send(self, outputs: Mapping[str, float], t: float) -> None:
        self.take(self._received(outputs), t)

    def take(self, measurement: dict[str, float], t: float) -> None:
        """The ECU's side of a sample sent at ``t`` [s]: ``measurement`` as the frames carry
        it. As ecu-run's node does: a Sensors frame it refuses as implausible is not computed
        (nor kept as the newest sample); a SensorsTrueVel frame it accepts gives the last true
        velocities, which replace those of a refused one (none yet: the node's failsafe
        answer)."""
        if not self.timing.event_driven:
            self._run_tasks(t - self.dt)  # the tasks before this sample arrived
        refused = self.refusals.refused("Sensors", {n: measurement[n] for n in SENSOR_SIGNALS},
                                        t)
        vel_refused = False
        if self.ideal_sensors:
            vel = {n: measurement[n] for n in TRUE_VEL_SIGNALS}
            vel_refused = self.refusals.refused("SensorsTrueVel", vel, t)
            if not vel_refused:
                self._last_vel = vel
        if refused:
            return
        if vel_refused:
            if self._last_vel is None:
                failsafe = self.watchdog.failsafe
                self._hold(failsafe.current, failsafe.c_demand, t - self.dt)
                return
            measurement = {**measurement, **self._last_vel}
        if self.timing.event_driven:
            self._compute(measurement, t - self.dt, self.dt)
        else:
            self._latest = measurement

    def _received(self, outputs: Mapping[str, float]) -> dict[str, float]:
        """What the ECU reads of the Sensors (and SensorsTrueVel) frame."""
        if self.scaling is None:
            return {n: outputs[n] for n in self.names}
        values = self.scaling.through("Sensors", outputs)
        if self._frame_is_names:
            return values
        if self.ideal_sensors:
            values.update(self.scaling.through("SensorsTrueVel", outputs))
        return {n: values[n] for n in self.names}

    def _compute(self, measurement: Mapping[str, float], at: float, dt: float) -> None:
        """One ECU computation started at ``at`` [s]; its command leaves after the delay."""
        cmd = self.core.step(measurement, dt)
        self._hold(cmd.current, cmd.c_demand, at)

    def _hold(self, current: float, c_demand: float, at: float) -> None:
        """The ECU's answer computed at ``at`` [s], as the CurrentCommand frame carries it,
        leaves after the compute delay."""
        if self.scaling is not None:
            got = self.scaling.through("CurrentCommand", {"current": current,
                                                          "c_demand": c_demand},
                                       APPLIED_SIGNALS)
            current, c_demand = float(got["current"]), float(got["c_demand"])
        self._queue.hold(at + self.timing.compute_delay,
                         ActuatorCommand(current, c_demand, self.dt, False))

    def params(self) -> LinkParams:
        """The timing (see :class:`LinkParams`)."""
        tasks = None if self._tasks is None else (self._tasks.period, self._tasks.origin)
        return LinkParams(self.timing.compute_delay, tasks,
                          {n: self.refusals.limits.limit(n) for n in self.names})

    def state(self) -> LinkState:
        """A copy of the link's state (see :meth:`load_state`)."""
        return LinkState(self._cmd, self._queue.state(),
                         None if self._tasks is None else self._tasks.state(),
                         None if self._latest is None else dict(self._latest),
                         self.watchdog.last_valid_t,
                         None if self._last_vel is None else dict(self._last_vel))

    def load_state(self, state: LinkState) -> None:
        """Go on from ``state`` (one :meth:`state` gave, here or in a compiled twin); the
        task index only with the link's own period."""
        self._cmd = state.applied
        self._queue.load_state(state.pending)
        if self._tasks is not None and state.next_task is not None:
            self._tasks.load_state(state.next_task)
        if state.latest is not None:
            self._latest = dict(state.latest)
        self.watchdog.last_valid_t = state.last_valid
        if state.last_vel is not None:
            self._last_vel = dict(state.last_vel)

    def close(self) -> None:
        pass


class ConstantLink:
    """A link that always applies the same command (the passive baseline needs no ECU)."""

    def __init__(self, command: ActuatorCommand):
        self._cmd = command

    def start(self, outputs: Mapping[str, float], t: float) -> None:
        pass

    def command(self, t: float) -> ActuatorCommand:
        return self._cmd

    def state(self) -> LinkState:
        """The command, nothing pending (as :meth:`InProcessLink.state`)."""
        return LinkState(self._cmd, [])

    def send(self, outputs: Mapping[str, float], t: float) -> None:
        pass

    def close(self) -> None:
        pass
