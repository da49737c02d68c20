"""What the bench applies to the plant each tick, and what it needs from an ECU link.

Every link has the same timing: the sensor values sent at the end of tick k produce the
command that tick k+1 applies (one-tick actuation delay, sample and hold).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Protocol


@dataclass
class ActuatorCommand:
    """The command a tick applies: current [A], damping [N s/m], its age [s], failsafe flag."""

    current: float
    c_demand: float
    age_s: float = 0.0
    failsafe: bool = False


class EcuLink(Protocol):
    """What the bench needs from an ECU connection."""

    def start(self, outputs: Mapping[str, float], t: float) -> None: ...
    def command(self, t: float) -> ActuatorCommand: ...
    def send(self, outputs: Mapping[str, float], t: float) -> None: ...
    def close(self) -> None: ...


@dataclass
class WatchdogCounts:
    """What the bench's watchdog counted (BusLink's stats carry the same fields)."""

    watchdog_trips: int = 0
    failsafe_ticks: int = 0
    failsafe_events: list[tuple[float, str]] = field(default_factory=list)  # (t [s], what)


#: The most failsafe entries and exits a watchdog lists one by one.
_EVENTS_LISTED = 10_000


class BenchWatchdog:
    """The bench's watchdog over the ECU's commands, in simulated time: a tick applies the
    newest valid command (sample and hold) unless none came for longer than ``timeout_s``
    [s] (or none came at all): then the ``failsafe`` command, counted in ``counts``. The
    default never trips."""

    def __init__(self, timeout_s: float = math.inf, failsafe: ActuatorCommand | None = None,
                 counts: WatchdogCounts | None = None):
        self.timeout_s = timeout_s
        self.failsafe = failsafe or ActuatorCommand(0.0, 0.0, math.inf, True)
        self.counts = counts if counts is not None else WatchdogCounts()
        self.last_valid_t = 0.0  # [s] when a valid command last came
        self.in_failsafe = False

    def command(self, t: float, fresh: bool, held: ActuatorCommand | None) -> ActuatorCommand:
        """What the tick at ``t`` [s] applies; ``fresh``: a valid command came since the
        last tick, ``held`` the newest (None: none yet)."""
        if fresh:
            self.last_valid_t = t
        counts = self.counts
        if held is None or t - self.last_valid_t > self.timeout_s + 1e-12:
            if not self.in_failsafe:
                counts.watchdog_trips += 1
                self.in_failsafe = True
                self.event(t, "failsafe entered")
            counts.failsafe_ticks += 1
            return self.failsafe
        if self.in_failsafe:
            self.in_failsafe = False
            self.event(t, "failsafe left")
        return held

    def event(self, t: float, what: str) -> None:
        """List a failsafe entry or exit at ``t`` [s] (the first few thousand)."""
        if len(self.counts.failsafe_events) < _EVENTS_LISTED:
            self.counts.failsafe_events.append((round(t, 6), what))
