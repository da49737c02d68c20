"""The progress line of a real-time run, written by a thread of its own twice a second, so
that the real-time task neither formats text nor computes statistics."""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable

from hil.ecu_link.bus_link import BusLink
from hil.loop.scheduler import RealtimeScheduler, TickRecord
from hil.loop.tick import PlantLoop

PERIOD_S = 0.5  # wall-clock time between two progress lines


class WorstLateness:
    """The worst lateness of the ticks recorded so far [ns], read a window at a time (each
    tick's lateness is read once, however seldom a line is written)."""

    def __init__(self) -> None:
        self.seen = 0
        self.worst_ns = 0

    def update(self, rec: TickRecord) -> int:
        """Take in the ticks recorded since the last call; the worst lateness since the
        start [ns]."""
        if rec.ticks > self.seen:
            self.worst_ns = max(self.worst_ns, int(rec.lateness_ns[self.seen:rec.ticks].max()))
            self.seen = rec.ticks
        return self.worst_ns


def progress_text(t: float, duration_s: float, overruns: int, worst_ns: int,
                  failsafe_ticks: int) -> str:
    """One progress line: simulated time [s], overruns, the worst lateness since the start,
    failsafe ticks."""
    return (f"t = {t:7.2f} / {duration_s:.2f} s  overruns {overruns}  worst lateness since "
            f"the start {worst_ns / 1e3:8.1f} us  failsafe ticks {failsafe_ticks}")


class ProgressLine(threading.Thread):
    """Reads the loop's counters (never writes them) and writes one line: simulated time,
    overruns, the worst lateness since the start, failsafe ticks (on a terminal every
    :data:`PERIOD_S`, else every fourth of them).

    Start it before the real-time set-up (it stays an ordinary thread, not SCHED_FIFO) and
    :meth:`stop` it after the run.
    """

    def __init__(self, loop: PlantLoop, link: BusLink, sched: RealtimeScheduler,
                 duration_s: float, say: Callable[[str], None]):
        super().__init__(name="hil-progress", daemon=True)
        self.loop, self.link, self.sched, self.duration_s = loop, link, sched, duration_s
        self.say = say
        self._done = threading.Event()
        self._tty = sys.stderr.isatty()
        self._worst = WorstLateness()
        self.lines = 0

    def run(self) -> None:
        while not self._done.wait(PERIOD_S):
            rec = self.sched.record
            if rec is None or rec.ticks == self._worst.seen:
                continue
            line = progress_text(self.loop.last_t, self.duration_s, rec.overruns,
                                 self._worst.update(rec), self.link.stats.failsafe_ticks)
            self.lines += 1
            if self._tty:
                sys.stderr.write("\r" + line)
                sys.stderr.flush()
            elif self.lines % 4 == 0:
                self.say(line)

    def stop(self) -> None:
        """End the thread (within one period) and wait for it."""
        self._done.set()
        if self.is_alive():
            self.join(timeout=2 * PERIOD_S)
        if self._tty and self.lines:
            sys.stderr.write("\n")
