"""The machine's floor: the figures of several windows together, a probe that fails, and
what the kernel says the CPUs spent outside the run's tasks."""

import os
import time

import numpy as np
import pytest

from hil.loop.floor import (
    PLATFORM_TIMES,
    CpuTimes,
    FloorPhase,
    FloorProbe,
    floor_figures,
    floor_summary,
    measure_floor,
)
from hil.loop.scheduler import TickRecord
from hil.record.verdict import steal_text
from rt_process import CLK_TCK, PROC_STAT, cpu_times


def _record(lateness_us, period_us=1000):
    late = np.asarray(lateness_us, dtype=np.int64) * 1000
    rec = TickRecord(late, np.zeros_like(late), np.zeros(late.size, np.int32))
    rec.ticks = late.size
    rec.overruns = int(np.count_nonzero(late >= period_us * 1000))
    return rec


def test_two_windows_are_counted_together_and_apart():
    before, after = _record([1, 2, 1500, 3]), _record([5, 2500, 3000, 4, 1, 2])
    s = floor_summary({"before": FloorPhase(before, 0.25), "after": FloorPhase(after, 0.5)},
                      1000.0)
    assert (s["ticks"], s["overruns"], s["seconds"], s["steal_s"]) == (10, 3, 0.01, 0.75)
    assert s["overruns_per_10k"] == pytest.approx(3e4 / 10)
    assert s["lateness_us"]["max"] == 3000.0
    assert s["before"] == floor_figures([before], 1000.0, 0.25)
    assert s["before"]["overruns"] == 1 and s["before"]["steal_s"] == 0.25
    assert s["after"]["overruns"] == 2 and "ecu_cpu" not in s
    unknown = floor_summary({"before": FloorPhase(before, None), "after": FloorPhase(after, 0.5)},
                            1000.0)
    assert unknown["steal_s"] is None and unknown["after"]["steal_s"] == 0.5


def test_the_ecu_cpu_probes_add_up():
    probe = {"cpu": 0, "priority": 70, "ticks": 100, "overruns": 1, "overruns_per_10k": 100.0,
             "steal_s": 0.01}
    s = floor_summary({"before": FloorPhase(_record([1]), 0.0, probe),
                       "after": FloorPhase(_record([1]), 0.0, {**probe, "overruns": 3,
                                                                 "steal_s": 0.02})}, 1000.0)
    ecu = s["ecu_cpu"]
    assert (ecu["cpu"], ecu["ticks"], ecu["overruns"], ecu["overruns_per_10k"],
            ecu["steal_s"]) == (0, 200, 4, 200.0, 0.03)
    assert ecu["after"]["overruns"] == 3


@pytest.mark.realtime
def test_a_floor_loop_reads_the_steal_of_its_cpu():
    """A floor loop pinned to a CPU reads that CPU's steal around the loop (/proc/stat, 10 ms
    resolution: a short loop on a quiet host reads 0); one not pinned reads none."""
    cpu = sorted(os.sched_getaffinity(0))[0]
    old = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {cpu})
    try:
        before = cpu_times(cpu)["steal"]
        fig = measure_floor(1000.0, 0.2, cpu=cpu)
        after = cpu_times(cpu)["steal"]
    finally:
        os.sched_setaffinity(0, old)
    # read at both ends, within what the CPU's steal did around the loop (a loop that read
    # its user time, 0.2 s of spinning, would be above it)
    assert fig["ticks"] == 200 and fig["steal_s"] is not None
    assert 0.0 <= fig["steal_s"] <= after - before + 1e-9
    assert measure_floor(1000.0, 0.01)["steal_s"] is None


def test_a_probe_that_cannot_run_says_why_in_one_line():
    probe = FloorProbe(1000.0, 0.1, "no-such-strategy", 0, 70)
    probe.go()
    assert probe.figures() is None
    assert "invalid choice" in probe.error and "\n" not in probe.error


def test_cpu_times_see_the_work_done_on_a_cpu():
    """A thread pinned to one CPU that computes for 0.3 s of its own CPU time: that CPU's
    user and system time (/proc/stat, 10 ms resolution) grow by about as much; the run's
    platform figures have the steal, irq and softirq of the roles read at both ends."""
    cpu = sorted(os.sched_getaffinity(0))[0]
    old = os.sched_getaffinity(0)
    times = CpuTimes({"bench": cpu, "ecu": None})
    before = cpu_times(cpu)
    os.sched_setaffinity(0, {cpu})
    try:
        times.start()
        until = time.thread_time_ns() + 300_000_000
        while time.thread_time_ns() < until:
            pass
        times.stop()
    finally:
        os.sched_setaffinity(0, old)
    after = cpu_times(cpu)
    worked = (after["user"] + after["system"]) - (before["user"] + before["system"])
    assert worked >= 0.25
    fig = times.figures()
    assert set(fig) == {"bench"} and fig["bench"]["cpu"] == cpu
    assert set(fig["bench"]) == {"cpu", *PLATFORM_TIMES}
    # each within what the CPU's counter did around start and stop (not its user time)
    assert all(0.0 <= fig["bench"][k] <= after[k] - before[k] + 1e-9 for k in PLATFORM_TIMES)


def _with_ticks_added(text: str, cpu: int, ticks: dict[str, int]) -> str:
    """/proc/stat's ``text`` with ``ticks`` added to fields of ``cpu``'s line (man 5 proc:
    user nice system idle iowait irq softirq steal ...)."""
    fields = ("user", "nice", "system", "idle", "iowait", "irq", "softirq", "steal")
    lines = text.splitlines()
    for i, line in enumerate(lines):
        f = line.split()
        if f[0] == f"cpu{cpu}":
            for name, add in ticks.items():
                f[1 + fields.index(name)] = str(int(f[1 + fields.index(name)]) + add)
            lines[i] = " ".join(f)
    return "\n".join(lines) + "\n"


def test_the_platform_times_are_what_the_kernels_counters_did(tmp_path):
    """What the hypervisor and the interrupts took is the rise of the steal, irq and softirq
    counters of the CPU's line between start and stop: this machine's /proc/stat, then the same
    with 37, 5 and 2 ticks more (a quiet host's steal rises by 0, which any reading passes)."""
    cpu = sorted(os.sched_getaffinity(0))[0]
    stat = tmp_path / "stat"
    text = PROC_STAT.read_text()
    stat.write_text(text)
    times = CpuTimes({"bench": cpu, "ecu": None}, stat)
    times.start()
    stat.write_text(_with_ticks_added(text, cpu, {"steal": 37, "irq": 5, "softirq": 2,
                                                  "user": 90}))
    times.stop()
    assert times.figures() == {"bench": {"cpu": cpu, "steal": round(37 / CLK_TCK, 3),
                                         "irq": round(5 / CLK_TCK, 3),
                                         "softirq": round(2 / CLK_TCK, 3)}}
    assert times.steal_s("bench") == round(37 / CLK_TCK, 3) > 0
    assert cpu_times(cpu, tmp_path / "missing") is None


def test_steal_is_said_only_when_the_hypervisor_took_some():
    assert steal_text(None) is None and steal_text({}) is None
    assert steal_text({"bench": {"cpu": 1, "steal": 0.0, "irq": 0.0, "softirq": 0.0}}) is None
    text = steal_text({"bench": {"cpu": 1, "steal": 0.04, "irq": 0.0, "softirq": 0.0},
                       "ecu": {"cpu": 0, "steal": 0.0, "irq": 0.0, "softirq": 0.0}})
    assert text == ("the hypervisor ran something else on the bench's CPU 1 for 0.04 s "
                    "during the ticks (steal)")
    both = steal_text({"bench": {"cpu": 1, "steal": 0.04}, "ecu": {"cpu": 0, "steal": 0.02}})
    assert both.endswith("the bench's CPU 1 for 0.04 s and the ECU's CPU 0 for 0.02 s "
                         "during the ticks (steal)")
