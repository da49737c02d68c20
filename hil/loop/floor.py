"""The machine's own floor: the same scheduler with nothing to do, at the same rate, on the
same CPU and priority as the run. Its overruns are what the platform alone costs, the figure
to put beside the bench's."""

from __future__ import annotations

from hil.loop.scheduler import RealtimeScheduler


def measure_floor(rate_hz: float, seconds: float, strategy: str = "queue") -> dict:
    """Run an empty task for ``seconds`` [s] at ``rate_hz`` [Hz] with the run's overrun
    ``strategy`` in this thread (call it with the run's real-time set-up in force); its
    overruns and lateness [us]."""
    sched = RealtimeScheduler(rate_hz, strategy=strategy)
    n = max(1, int(round(seconds * rate_hz)))
    rec = sched.run(n, lambda k: None)
    return {"seconds": n / rate_hz, "ticks": rec.ticks, "overruns": rec.overruns,
            "overruns_per_10k": round(1e4 * rec.overruns / rec.ticks, 3),
            "lateness_us": rec.lateness_stats_us()}
