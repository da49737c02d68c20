"""The machine's floor: the figures of several windows together, and a probe that fails."""

import numpy as np
import pytest

from hil.loop.floor import FloorProbe, floor_figures, floor_summary
from hil.loop.scheduler import TickRecord


def _record(lateness_us, period_us=1000):
    late = np.asarray(lateness_us, dtype=np.int64) * 1000
    rec = TickRecord(late, np.zeros_like(late), np.zeros(late.size, np.int32))
    rec.ticks = late.size
    rec.overruns = int(np.count_nonzero(late >= period_us * 1000))
    return rec


def test_two_windows_are_counted_together_and_apart():
    before, after = _record([1, 2, 1500, 3]), _record([5, 2500, 3000, 4, 1, 2])
    s = floor_summary({"before": (before, None), "after": (after, None)}, 1000.0)
    assert (s["ticks"], s["overruns"], s["seconds"]) == (10, 3, 0.01)
    assert s["overruns_per_10k"] == pytest.approx(3e4 / 10)
    assert s["lateness_us"]["max"] == 3000.0
    assert s["before"] == floor_figures([before], 1000.0) and s["before"]["overruns"] == 1
    assert s["after"]["overruns"] == 2 and "ecu_cpu" not in s


def test_the_ecu_cpu_probes_add_up():
    probe = {"cpu": 0, "priority": 70, "ticks": 100, "overruns": 1, "overruns_per_10k": 100.0}
    s = floor_summary({"before": (_record([1]), probe),
                       "after": (_record([1]), {**probe, "overruns": 3})}, 1000.0)
    ecu = s["ecu_cpu"]
    assert (ecu["cpu"], ecu["ticks"], ecu["overruns"], ecu["overruns_per_10k"]) == (
        0, 200, 4, 200.0)
    assert ecu["after"]["overruns"] == 3


def test_a_probe_that_cannot_run_says_why_in_one_line():
    probe = FloorProbe(1000.0, 0.1, "no-such-strategy", 0, 70)
    probe.go()
    assert probe.figures() is None
    assert "invalid choice" in probe.error and "\n" not in probe.error
