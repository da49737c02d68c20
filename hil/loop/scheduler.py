"""Fixed-rate real-time scheduler on absolute deadlines.

Tick ``k`` is due at ``t0 + k * period`` (integer nanoseconds from ``perf_counter_ns``; time
is never accumulated). The scheduler sleeps until shortly before the deadline, then spins.
Every tick records its lateness (start minus deadline), its execution time and the loop
thread's CPU time at its start (so a stall says whether the thread was busy or did not run at
all: held by the OS or the hypervisor). A tick that
cannot start before the next tick's deadline is an overrun; like xPC Target, the default
policy is to continue and report, or to abort after ``max_overruns``.

What a loop held up for longer than a period does next is its overrun strategy (the names
are dSPACE's): ``queue`` (default) runs the late ticks back to back until it is on schedule
again, so wall clock and simulated time stay together; ``skip`` drops the sampling instants
that passed and runs the next tick at the newest one, so each missed instant is one overrun
and simulated time falls behind wall clock by the missed periods. Either way simulated time
advances by exactly one step per tick run. A queued loop whose tick takes ``tau`` of a period
``P`` needs ``P / (P - tau)`` times the overruns of an empty loop to catch up after the same
stall; a skipping loop needs the same count as the empty one.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from hil.errors import RealtimeAbort

#: What a loop does after missing deadlines (see the module's docstring).
OVERRUN_STRATEGIES = ("queue", "skip")


@dataclass
class TickRecord:
    """Per-tick timing records [ns], filled up to ``ticks``; ``dropped`` counts the sampling
    instants the ``skip`` strategy dropped before each tick (0 when queueing); ``cpu_ns`` is
    the loop thread's CPU time at each tick's start [ns] since the loop began (empty when not
    measured): its difference between two starts is how long the thread ran in between;
    ``period_ns`` is the loop's period [ns]."""

    lateness_ns: np.ndarray
    exec_ns: np.ndarray
    dropped: np.ndarray
    cpu_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    period_ns: int = 0
    ticks: int = 0
    overruns: int = 0
    overrun_ticks: list[int] = field(default_factory=list)

    @property
    def skipped(self) -> int:
        """Sampling instants the ``skip`` strategy dropped (each one an overrun)."""
        return int(self.dropped[: self.ticks].sum())

    @property
    def longest_skip(self) -> int:
        """The most instants dropped at once: the longest stall, in periods."""
        return int(self.dropped[: self.ticks].max()) if self.ticks else 0

    def lateness_stats_us(self) -> dict[str, float]:
        """Lateness percentiles p50/p99/p99.9 and max [us] over the recorded ticks."""
        return percentiles_us(self.lateness_ns[: self.ticks])

    def exec_stats_us(self) -> dict[str, float]:
        """Task execution time percentiles [us] over the recorded ticks."""
        return percentiles_us(self.exec_ns[: self.ticks])


def percentiles_us(values_ns: np.ndarray) -> dict[str, float]:
    """Percentiles p50/p99/p99.9 and the max [us] of durations [ns] (NaN when empty)."""
    if values_ns.size == 0:
        return {"p50": float("nan"), "p99": float("nan"), "p999": float("nan"),
                "max": float("nan")}
    p50, p99, p999 = np.percentile(values_ns, [50, 99, 99.9]) / 1e3
    return {"p50": round(float(p50), 2), "p99": round(float(p99), 2),
            "p999": round(float(p999), 2), "max": round(float(values_ns.max()) / 1e3, 2)}


#: How long before a deadline the loop stops sleeping and spins [ns]: a wake-up from sleep
#: is late by tens of microseconds on a VM, a spin is not.
SPIN_NS = 150_000
#: The most of a period the spin may take. Linux stops a SCHED_FIFO task for the rest of each
#: second once it has run for ``kernel.sched_rt_runtime_us`` of it (950 ms by default): a
#: loop whose tick and spin fill its CPU would stop for 50 ms every second.
SPIN_SHARE = 0.25


def default_spin_ns(period_ns: int) -> int:
    """The spin before each deadline [ns] for a period [ns]: :data:`SPIN_NS`, at most
    :data:`SPIN_SHARE` of the period."""
    return min(SPIN_NS, int(SPIN_SHARE * period_ns))


class RealtimeScheduler:
    """Run a task at a fixed rate on absolute deadlines.

    ``task(k)`` runs once per tick; returning False stops the loop after that tick.
    ``spin_ns`` is how long before a deadline the scheduler stops sleeping and spins; None:
    :data:`SPIN_NS`, at most :data:`SPIN_SHARE` of the period (see there). ``strategy`` is one
    of :data:`OVERRUN_STRATEGIES`. ``cpu_clock`` is the calling thread's CPU time [ns].
    """

    def __init__(self, rate_hz: float, *, spin_ns: int | None = None,
                 max_overruns: int | None = None, strategy: str = "queue",
                 clock: Callable[[], int] = time.perf_counter_ns,
                 sleep: Callable[[float], None] = time.sleep,
                 cpu_clock: Callable[[], int] = time.thread_time_ns):
        if rate_hz <= 0:
            raise ValueError("rate_hz must be positive")
        if strategy not in OVERRUN_STRATEGIES:
            raise ValueError(f"unknown overrun strategy {strategy!r}; choose "
                             f"{' or '.join(OVERRUN_STRATEGIES)}")
        self.skips = strategy == "skip"
        self.period_ns = round(1e9 / rate_hz)
        self.spin_ns = spin_ns if spin_ns is not None else default_spin_ns(self.period_ns)
        self.max_overruns = max_overruns
        self._clock = clock
        self._sleep = sleep
        self._cpu_clock = cpu_clock
        self.record: TickRecord | None = None
        self.stop_requested = False
        self.late_ns = 0  # lateness of the tick being run, for tasks that adapt to it
        #: The wall time of tick 0's deadline (t = 0) [s since the epoch], once run() starts.
        self.t0_wall_s: float | None = None

    def run(self, n_ticks: int, task: Callable[[int], bool | None],
            start_delay_ns: int = 2_000_000, idle: Callable[[], None] | None = None,
            idle_min_ns: int = 300_000) -> TickRecord:
        """Run ``n_ticks`` ticks (or until the task or ``stop_requested`` ends the loop).

        ``idle()``, when given, runs after a tick whose next deadline is at least
        ``idle_min_ns`` away: background work (writing the records) in the slack of the
        period, never in the task and never past a deadline it can see coming; it must do a
        bounded piece of work per call.
        """
        rec = TickRecord(np.zeros(n_ticks, np.int64), np.zeros(n_ticks, np.int64),
                         np.zeros(n_ticks, np.int32), np.zeros(n_ticks, np.int64),
                         period_ns=self.period_ns)
        self.record = rec
        clock, sleep, period, spin = self._clock, self._sleep, self.period_ns, self.spin_ns
        cpu_clock = self._cpu_clock
        cpu0 = cpu_clock()
        deadline = clock() + start_delay_ns
        self.t0_wall_s = time.time() + (deadline - clock()) * 1e-9
        for k in range(n_ticks):
            now = clock()
            remaining = deadline - now
            if remaining > spin:
                sleep((remaining - spin) * 1e-9)
            while clock() < deadline:
                pass
            start = clock()
            rec.cpu_ns[k] = cpu_clock() - cpu0
            late = start - deadline
            missed = late // period if late >= period else 0
            if missed and self.skips:  # the instants that passed are dropped
                deadline += missed * period
                late -= missed * period
                rec.dropped[k] = missed
            self.late_ns = late
            keep_going = task(k)
            end = clock()
            rec.lateness_ns[k] = late
            rec.exec_ns[k] = end - start
            rec.ticks = k + 1
            if missed:  # queue: this tick is one overrun; skip: each dropped instant is one
                self._overrun(rec, k, missed if self.skips else 1)
            if keep_going is False or self.stop_requested:
                break
            deadline += period
            if idle is not None and deadline - clock() > idle_min_ns:
                idle()
        return rec

    def _overrun(self, rec: TickRecord, k: int, count: int) -> None:
        """Count ``count`` overruns at tick k; abort past ``max_overruns``."""
        rec.overruns += count
        if len(rec.overrun_ticks) < 1000:
            rec.overrun_ticks.append(k)
        if self.max_overruns is not None and rec.overruns > self.max_overruns:
            raise RealtimeAbort(f"{rec.overruns} overruns by tick {k} exceed the limit of "
                                f"{self.max_overruns} (--max-overruns)")
