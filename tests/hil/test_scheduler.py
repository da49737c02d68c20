"""The real-time scheduler: absolute deadlines, per-tick records, overrun counting."""

import time

import numpy as np
import pytest

from hil.errors import RealtimeAbort
from hil.loop.scheduler import SPIN_NS, SPIN_SHARE, RealtimeScheduler
from hil.record.realtime_summary import bench_silences


class FakeClock:
    """A clock that advances only when the task or the sleep says so (deterministic)."""

    def __init__(self):
        self.now = 0

    def __call__(self):
        self.now += 100  # every read costs 0.1 us
        return self.now

    def sleep(self, seconds):
        self.now += int(seconds * 1e9)


def test_simulated_time_is_ticks_times_step_and_deadlines_are_absolute():
    clock = FakeClock()
    sched = RealtimeScheduler(1000, clock=clock, sleep=clock.sleep)
    starts = []

    def task(k):
        starts.append(clock.now)
        clock.now += 300_000  # 0.3 ms of work

    rec = sched.run(5000, task, start_delay_ns=0)
    assert rec.ticks == 5000
    # tick k starts at its deadline k*1ms (within the clock's read granularity), never drifts
    starts = np.asarray(starts)
    deadlines = starts[0] + np.arange(5000) * 1_000_000
    assert np.all(np.abs(starts - deadlines) < 2_000)
    assert rec.overruns == 0


def test_a_slow_tick_is_counted_as_an_overrun_and_the_next_ticks_catch_up():
    clock = FakeClock()
    sched = RealtimeScheduler(1000, clock=clock, sleep=clock.sleep)

    def task(k):
        clock.now += 3_500_000 if k == 100 else 200_000

    rec = sched.run(300, task, start_delay_ns=0)
    # tick 100 took 3.5 ms, so ticks 101..104 start back to back, 0.2 ms of work each:
    # late by 2.5, 1.7, 0.9 and 0.1 ms; the first two could not start before the next deadline
    late_ms = rec.lateness_ns[101:106] / 1e6
    assert late_ms[:4] == pytest.approx([2.5, 1.7, 0.9, 0.1], abs=0.01)
    assert rec.overruns == 2
    assert rec.overrun_ticks == [101, 102]
    assert late_ms[4] < 0.01
    stats = rec.lateness_stats_us()
    assert stats["max"] == pytest.approx(2500, abs=10)


def test_abort_policy_raises_after_the_limit():
    clock = FakeClock()
    sched = RealtimeScheduler(1000, clock=clock, sleep=clock.sleep, max_overruns=2)

    def task(k):
        clock.now += 5_000_000 if k == 10 else 100_000

    with pytest.raises(RealtimeAbort, match="exceed the limit of 2"):
        sched.run(100, task, start_delay_ns=0)
    assert sched.record.overruns == 3


@pytest.mark.realtime
def test_wall_clock_run_paces_itself():
    sched = RealtimeScheduler(1000)
    t0 = time.perf_counter()
    rec = sched.run(200, lambda k: None, start_delay_ns=0)
    wall = time.perf_counter() - t0
    assert rec.ticks == 200
    assert wall == pytest.approx(0.199, abs=0.05)


def test_rate_must_be_positive():
    with pytest.raises(ValueError):
        RealtimeScheduler(0)


def test_the_spin_leaves_most_of_a_short_period_asleep():
    """The kernel stops a SCHED_FIFO task that fills its CPU for 50 ms of every second
    (kernel.sched_rt_runtime_us): at 5 and 10 kHz the spin must not fill the period."""
    assert RealtimeScheduler(1000).spin_ns == SPIN_NS  # 1 kHz: the full spin
    for rate in (5000, 10_000, 20_000):
        sched = RealtimeScheduler(rate)
        assert sched.spin_ns == pytest.approx(SPIN_SHARE * sched.period_ns, abs=1)
    assert RealtimeScheduler(10_000, spin_ns=90_000).spin_ns == 90_000  # asked for: kept


def test_a_short_period_sleeps_before_it_spins():
    clock = FakeClock()
    sleeps = []

    def sleep(seconds):
        sleeps.append(seconds)
        clock.sleep(seconds)

    sched = RealtimeScheduler(5000, clock=clock, sleep=sleep)
    rec = sched.run(1000, lambda k: setattr(clock, "now", clock.now + 80_000), start_delay_ns=0)
    assert rec.overruns == 0
    # 200 us period, 80 us of work, 50 us of spin: each wait sleeps about 70 us of its 120 us
    assert len(sleeps) >= 990
    assert np.median(sleeps) == pytest.approx(70e-6, abs=2e-6)


def test_skip_drops_the_missed_instants_and_counts_each_one():
    clock = FakeClock()
    sched = RealtimeScheduler(1000, clock=clock, sleep=clock.sleep, strategy="skip")
    starts = []

    def task(k):
        starts.append(clock.now)
        clock.now += 3_500_000 if k == 100 else 200_000

    rec = sched.run(300, task, start_delay_ns=0)
    # tick 100 ran 3.5 ms from deadline 100: tick 101 wakes 2.5 ms late, so instants 101 and
    # 102 are dropped and it runs for instant 103 (0.5 ms late, under a period); the queue
    # strategy counts the same two overruns (the test above)
    assert rec.skipped == 2
    assert rec.longest_skip == 2
    assert rec.overruns == 2
    assert rec.overrun_ticks == [101]
    assert rec.lateness_ns[101] / 1e6 == pytest.approx(0.5, abs=0.01)
    assert np.all(rec.lateness_ns[102:] < 10_000)
    # every tick ran (300), each a step of simulated time; wall clock is 2 periods ahead
    assert rec.ticks == 300
    assert (starts[-1] - starts[0]) / 1e6 == pytest.approx(299 + 2, abs=0.01)


def test_an_empty_loop_misses_as_many_deadlines_under_either_strategy():
    """The floor is the same whichever strategy the run uses: a tick held up 3.5 periods costs
    an empty loop two overruns when it queues (the next ticks late by 2.5 and 1.5 periods) and
    two dropped instants when it skips."""
    counts = {}
    for strategy in ("queue", "skip"):
        clock = FakeClock()

        def task(k, clock=clock):
            if k == 10:
                clock.now += 3_500_000

        sched = RealtimeScheduler(1000, clock=clock, sleep=clock.sleep, strategy=strategy)
        counts[strategy] = sched.run(100, task, start_delay_ns=0).overruns
    assert counts == {"queue": 2, "skip": 2}


def test_a_queued_loop_pays_period_over_slack_times_the_overruns_of_an_empty_one():
    """After the same stall, a loop whose tick takes tau of the period P catches up only by
    P - tau per tick: about P / (P - tau) times the empty loop's overruns (queue); skipping,
    it loses only the instants the stall took."""
    def overruns(strategy: str, tau_ns: int) -> int:
        clock = FakeClock()

        def task(k):
            clock.now += tau_ns + (20_000_000 if k == 10 else 0)  # one 20 ms stall

        sched = RealtimeScheduler(1000, clock=clock, sleep=clock.sleep, strategy=strategy)
        return sched.run(400, task, start_delay_ns=0).overruns

    empty = overruns("queue", 0)
    assert empty == 19  # the ticks after the stalled one, late by 19, 18, ..., 1 ms
    assert overruns("queue", 500_000) == pytest.approx(2 * empty, abs=2)  # P / (P - P/2) = 2
    assert overruns("queue", 750_000) == pytest.approx(4 * empty, abs=4)
    assert overruns("skip", 750_000) == empty


def test_an_unknown_strategy_is_refused():
    with pytest.raises(ValueError, match="queue or skip"):
        RealtimeScheduler(1000, strategy="drop")


@pytest.mark.parametrize("strategy", ["queue", "skip"])
def test_the_benchs_silences_are_the_gaps_between_tick_starts(strategy):
    """A 25 ms stall inside tick 100 (busy: on the thread's CPU clock) and a 30 ms one while
    asleep before tick 300: two gaps of at least the 20 ms watchdog between the starts of
    consecutive ticks (the task notes its own start times), the first inside a tick and
    run, the second between ticks and not run."""
    clock = FakeClock()
    busy = {"ns": 0}  # the thread's CPU clock: only the task's work counts
    starts = []

    def sleep(seconds):
        clock.sleep(seconds)
        if len(starts) == 300 and not getattr(sleep, "stalled", False):
            sleep.stalled = True
            clock.now += 30_000_000

    def task(k):
        starts.append(clock.now)
        work = 25_000_000 if k == 100 else 200_000
        clock.now += work
        busy["ns"] += work

    sched = RealtimeScheduler(1000, clock=clock, sleep=sleep, strategy=strategy,
                              cpu_clock=lambda: busy["ns"])
    rec = sched.run(500, task, start_delay_ns=0)
    silences = bench_silences(rec, 0.020, 1e-3)
    gaps_ms = np.diff(starts) / 1e6
    expected = np.flatnonzero(gaps_ms >= 20.0)
    assert list(expected) == [100, 299] and silences["count"] == 2
    listed = silences["listed"]
    assert [g["at_s"] for g in listed] == pytest.approx([0.101, 0.300])
    for g, i in zip(listed, expected, strict=True):
        assert g["ms"] == pytest.approx(gaps_ms[i], abs=0.01)
    assert listed[0]["in_tick_ms"] == pytest.approx(25.0, abs=0.01)
    assert listed[1]["between_ticks_ms"] > 30.0 and listed[1]["in_tick_ms"] < 0.3
    assert listed[0]["ran_ms"] == pytest.approx(25.0, abs=0.01)
    assert listed[1]["ran_ms"] == pytest.approx(0.2, abs=0.01)
    assert silences["longest_ms"] == pytest.approx(gaps_ms.max(), abs=0.01)


@pytest.mark.realtime
def test_a_silence_says_whether_the_loop_thread_ran_real_clocks():
    """Real clocks: a tick that computes for 25 ms of its thread's CPU time and one that
    sleeps 25 ms (blocked, as when held from outside) are both silences past a 20 ms
    watchdog; only the first one ran."""
    def task(k):
        if k == 10:
            until = time.thread_time_ns() + 25_000_000
            while time.thread_time_ns() < until:
                pass
        elif k == 30:
            time.sleep(0.025)

    sched = RealtimeScheduler(1000)
    rec = sched.run(50, task)
    silences = bench_silences(rec, 0.020, 1e-3)
    by_tick = {round(g["at_s"] * 1e3) - 1: g for g in silences["listed"]}
    assert {10, 30} <= set(by_tick), silences
    assert by_tick[10]["ran_ms"] >= 25.0
    assert by_tick[30]["ran_ms"] < 0.5 * by_tick[30]["ms"]
