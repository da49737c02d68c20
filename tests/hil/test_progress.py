"""The real-time progress line: its worst lateness is the worst since the start of the run,
whichever windows of ticks the line happened to be written after."""

import numpy as np

from hil.loop.progress import WorstLateness, progress_text
from hil.loop.scheduler import TickRecord


def _record(lateness_us: list[float]) -> TickRecord:
    n = len(lateness_us)
    return TickRecord(np.array(lateness_us, np.int64) * 1000, np.zeros(n, np.int64),
                      np.zeros(n, np.int32), period_ns=1_000_000)


def test_the_worst_lateness_is_since_the_start():
    lateness = [3.0] * 2000
    lateness[10] = 480.0  # early in the run, in the first window
    lateness[1500] = 120.0  # later, smaller
    rec = _record(lateness)
    worst = WorstLateness()
    seen = []
    for ticks in (500, 1000, 1499, 1501, 2000):  # the windows the thread happens to read
        rec.ticks = ticks
        seen.append(worst.update(rec))
    assert seen == [480_000] * 5  # never the last window's own maximum (3 us, 120 us)
    rec.ticks = 2000
    assert worst.update(rec) == 480_000  # nothing new: the same
    assert "worst lateness since the start    480.0 us" in progress_text(
        2.0, 10.0, 0, worst.worst_ns, 0)


def test_a_later_worse_tick_raises_it():
    rec = _record([5.0, 7.0, 2.0, 900.0, 1.0])
    worst = WorstLateness()
    rec.ticks = 3
    assert worst.update(rec) == 7_000
    rec.ticks = 5
    assert worst.update(rec) == 900_000
