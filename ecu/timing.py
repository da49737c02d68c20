"""When the ECU computes and when its commands leave: the one timing model of the ECU node
(wall clock) and of the offline link (simulated time).

* **Event-driven** (``period`` None, the default): each sensor sample starts a computation at
  once; its command leaves ``compute_delay`` seconds later.
* **Own period**: the ECU runs its task at ``phase + j * period`` on its own clock (time
  from the task count, never accumulated), whatever the bench sends; each task takes the
  newest sample, steps the estimator by ``period`` and its command leaves ``compute_delay``
  later. Samples that came between two tasks are not used; a task instant that passed
  while the ECU was busy is skipped and counted.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

__all__ = ["CommandQueue", "EcuTiming", "TaskClock", "receive_spin_s"]

#: The longest the node polls the bus on either side of a frame's expected arrival [s].
RECEIVE_SPIN_MAX_S = 100e-6
#: The most of a frame period it polls on either side (so at most twice this in all).
RECEIVE_SPIN_SHARE = 0.15


def receive_spin_s(frame_period_s: float) -> float:
    """How long before and after a Sensors frame's expected arrival an event-driven node
    polls the bus instead of blocking in it [s], for frames ``frame_period_s`` [s] apart.

    A receiver blocked in the socket must be woken by the sender's system call on the other
    CPU (on a VM an inter-processor interrupt through the hypervisor, about 14 us of the
    sender's ``sendto``: ``bench/wakeup_cost.py``); one that polls when the frame comes is
    not, and answers sooner. :data:`RECEIVE_SPIN_MAX_S`, at most :data:`RECEIVE_SPIN_SHARE`
    of the period.
    """
    return min(RECEIVE_SPIN_MAX_S, RECEIVE_SPIN_SHARE * frame_period_s)


@dataclass(frozen=True)
class EcuTiming:
    """The ECU's compute delay [s], its own task period [s] (None: one computation per
    sample) and the phase of its first task [s]."""

    compute_delay: float = 0.0
    period: float | None = None
    phase: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.compute_delay) and self.compute_delay >= 0):
            raise ValueError(f"compute delay must be >= 0 s, got {self.compute_delay!r}")
        if self.period is not None and not (math.isfinite(self.period) and self.period > 0):
            raise ValueError(f"ECU period must be > 0 s, got {self.period!r}")
        if not (math.isfinite(self.phase) and self.phase >= 0):
            raise ValueError(f"ECU phase must be >= 0 s, got {self.phase!r}")

    @property
    def event_driven(self) -> bool:
        """True when each sample is answered (no own period)."""
        return self.period is None

    @property
    def ideal(self) -> bool:
        """True for the bench's historic ECU: event-driven with no delay."""
        return self.period is None and self.compute_delay == 0.0


class CommandQueue:
    """Commands computed but not yet sent: (release time [s], command), oldest first."""

    def __init__(self) -> None:
        self._items: deque[tuple[float, Any]] = deque()

    def hold(self, release: float, command: Any) -> None:
        self._items.append((release, command))

    def due(self, now: float) -> list[Any]:
        """The commands whose release time is at or before ``now``, in order."""
        out = []
        items = self._items
        while items and items[0][0] <= now:
            out.append(items.popleft()[1])
        return out

    def next_release(self) -> float | None:
        return self._items[0][0] if self._items else None

    def state(self) -> list[tuple[float, Any]]:
        """(release time [s], command) of every command held, oldest first (a copy)."""
        return list(self._items)

    def load_state(self, items: list[tuple[float, Any]]) -> None:
        """Hold exactly ``items`` (release time [s], command), oldest first, instead."""
        self._items = deque(items)

    def __len__(self) -> int:
        return len(self._items)


class TaskClock:
    """Task instants ``t0 + phase + j * period`` of an ECU with its own period."""

    def __init__(self, period: float, t0: float, phase: float = 0.0):
        self.period = period
        self.origin = t0 + phase
        self.j = 0  # index of the next task
        self.skipped = 0  # task instants that passed while the ECU was late

    def next_time(self) -> float:
        return self.origin + self.j * self.period

    def state(self) -> int:
        """The index j of the next task (period and origin are the clock's parameters)."""
        return self.j

    def load_state(self, j: int) -> None:
        """Go on with task ``j`` next."""
        self.j = j

    def due(self, now: float) -> float | None:
        """The newest task instant at or before ``now`` not yet run (older ones that also
        passed are skipped and counted), or None."""
        if now < self.next_time():
            return None
        newest = int(math.floor((now - self.origin) / self.period + 1e-9))
        self.skipped += newest - self.j
        self.j = newest + 1
        return self.origin + newest * self.period
