"""The machine's own floor: the same scheduler with nothing to do, at the same rate, on the
same CPU and priority as the run. Its overruns are what the platform alone costs, the figure
to put beside the bench's.

``hil-run --floor S`` measures it for S seconds before the run and S after it (a VM's floor
changes several times over within minutes, so one window alone says little), on the bench's
CPU in the bench's process and, for a spawned ECU, on the ECU's CPU at the ECU's priority in
a probe process (``python -m hil.loop.floor``) that runs at the same time. Over the ticks
themselves, :class:`CpuTimes` takes what the kernel says the bench's and the ECU's CPUs spent
outside any task: interrupts and the hypervisor's steal.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hil.loop.scheduler import (
    OVERRUN_STRATEGIES,
    RealtimeScheduler,
    TickRecord,
    percentiles_us,
)
from rt_process import PROC_STAT, cpu_times, prepare_realtime

#: When the floor is measured, in the summary's order.
FLOOR_PHASES = ("before", "after")


def floor_record(rate_hz: float, seconds: float, strategy: str = "queue") -> TickRecord:
    """Run an empty task for ``seconds`` [s] at ``rate_hz`` [Hz] with the overrun
    ``strategy`` in this thread (call it with the run's real-time set-up in force)."""
    sched = RealtimeScheduler(rate_hz, strategy=strategy)
    return sched.run(max(1, int(round(seconds * rate_hz))), lambda k: None)


@dataclass
class FloorPhase:
    """One window of the floor: the bench CPU's loop, what the hypervisor took from that CPU
    meanwhile (``steal_s`` [s], None where the kernel does not say) and the ECU CPU's probe
    (its figures, None when not probed)."""

    record: TickRecord
    steal_s: float | None = None
    probe: dict | None = None


def _total(values: Sequence[float | None]) -> float | None:
    """The sum, None when any is None."""
    return None if any(v is None for v in values) else round(sum(values), 3)


def floor_figures(records: Sequence[TickRecord], rate_hz: float,
                  steal_s: float | None = None) -> dict:
    """Seconds, ticks, overruns (also per 10,000 ticks), lateness [us] and the steal
    ``steal_s`` [s] of the floor loops ``records`` together."""
    ticks = sum(r.ticks for r in records)
    overruns = sum(r.overruns for r in records)
    lateness = np.concatenate([r.lateness_ns[: r.ticks] for r in records])
    return {"seconds": round(ticks / rate_hz, 6), "ticks": ticks, "overruns": overruns,
            "overruns_per_10k": round(1e4 * overruns / ticks, 3) if ticks else None,
            "lateness_us": percentiles_us(lateness), "steal_s": steal_s}


def floor_phase(rate_hz: float, seconds: float, strategy: str = "queue",
                cpu: int | None = None) -> FloorPhase:
    """One floor window (:func:`floor_record`) with the steal of ``cpu`` (the one this thread
    is pinned to, None: not read) meanwhile."""
    times = CpuTimes({"floor": cpu})
    times.start()
    record = floor_record(rate_hz, seconds, strategy)
    times.stop()
    return FloorPhase(record, times.steal_s("floor"))


def measure_floor(rate_hz: float, seconds: float, strategy: str = "queue",
                  cpu: int | None = None) -> dict:
    """The figures (:func:`floor_figures`) of one :func:`floor_phase`."""
    phase = floor_phase(rate_hz, seconds, strategy, cpu)
    return floor_figures([phase.record], rate_hz, phase.steal_s)


def floor_summary(phases: dict[str, FloorPhase], rate_hz: float) -> dict:
    """The summary's ``floor``: the bench CPU's figures over all ``phases`` (when -> its
    :class:`FloorPhase`), each phase's, and the ECU CPU's."""
    out = floor_figures([ph.record for ph in phases.values()], rate_hz,
                        _total([ph.steal_s for ph in phases.values()]))
    for when, ph in phases.items():
        out[when] = floor_figures([ph.record], rate_hz, ph.steal_s)
    probes = {when: ph.probe for when, ph in phases.items() if ph.probe is not None}
    if probes:
        ticks = sum(f["ticks"] for f in probes.values())
        overruns = sum(f["overruns"] for f in probes.values())
        first = next(iter(probes.values()))
        out["ecu_cpu"] = {"cpu": first["cpu"], "priority": first["priority"], "ticks": ticks,
                          "overruns": overruns,
                          "overruns_per_10k": round(1e4 * overruns / ticks, 3),
                          "steal_s": _total([f.get("steal_s") for f in probes.values()]),
                          **probes}
    return out


#: The parts of a CPU's time that no task of the run spent [s] (/proc/stat).
PLATFORM_TIMES = ("steal", "irq", "softirq")


class CpuTimes:
    """What the CPUs of a run (``cpus``: role -> CPU, e.g. ``{"bench": 1, "ecu": 0}``) spent
    on the hypervisor (steal) and on interrupts between :meth:`start` and :meth:`stop`, as
    /proc/stat (or the file ``stat`` in its format) says."""

    def __init__(self, cpus: dict[str, int | None], stat: Path = PROC_STAT):
        self.cpus = {role: cpu for role, cpu in cpus.items() if cpu is not None}
        self.stat = stat
        self._start: dict[str, dict] = {}
        self._stop: dict[str, dict] = {}

    def start(self) -> None:
        self._start = self._read()

    def stop(self) -> None:
        self._stop = self._read()

    def _read(self) -> dict[str, dict]:
        return {role: t for role, cpu in self.cpus.items()
                if (t := cpu_times(cpu, self.stat))}

    def steal_s(self, role: str) -> float | None:
        """What the hypervisor took from ``role``'s CPU [s]; None when it was not read at
        both ends."""
        return self.figures().get(role, {}).get("steal")

    def figures(self) -> dict:
        """Role -> its CPU and the seconds of each of :data:`PLATFORM_TIMES` (1/100 s
        resolution), for the roles read at both ends."""
        out = {}
        for role, end in self._stop.items():
            begin = self._start.get(role)
            if begin is not None:
                out[role] = {"cpu": self.cpus[role], **{
                    k: round(end[k] - begin[k], 3) for k in PLATFORM_TIMES}}
        return out


class FloorProbe:
    """A floor loop in its own process, pinned to ``cpu`` at SCHED_FIFO ``priority``: the
    machine's floor where the ECU runs. :meth:`go` starts it; :meth:`figures` waits for its
    figures (None if it failed)."""

    def __init__(self, rate_hz: float, seconds: float, strategy: str, cpu: int,
                 priority: int):
        self.cpu, self.priority, self.seconds = cpu, priority, seconds
        self.error: str | None = None
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "hil.loop.floor", "--rate", f"{rate_hz!r}", "--seconds",
             f"{seconds!r}", "--strategy", strategy, "--cpu", str(cpu), "--priority",
             str(priority)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.ready = self._proc.stdout.readline().strip() == "ready"

    def go(self) -> None:
        """Start the loop (its real-time set-up is done)."""
        if self.ready:
            self._proc.stdin.write("go\n")
            self._proc.stdin.flush()

    def figures(self) -> dict | None:
        """The probe's figures, with its CPU and priority; None if it did not run (then
        :attr:`error` says why, in one line)."""
        try:
            out, err = self._proc.communicate(timeout=self.seconds + 30.0)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.communicate()
            self.error = f"no figures within {self.seconds + 30.0:g} s"
            return None
        if not self.ready or self._proc.returncode != 0:
            lines = err.strip().splitlines()
            self.error = (f"exit {self._proc.returncode}"
                          + (f": {lines[-1]}" if lines else ""))
            return None
        return {"cpu": self.cpu, "priority": self.priority, **json.loads(out)}


def main(argv: list[str] | None = None) -> int:
    """The probe: set up real time, say ``ready``, wait for ``go``, print the figures."""
    ap = argparse.ArgumentParser(prog="python -m hil.loop.floor",
                                 description="a bare real-time loop: the machine's floor")
    ap.add_argument("--rate", type=float, required=True, help="loop rate [Hz]")
    ap.add_argument("--seconds", type=float, required=True, help="how long [s]")
    ap.add_argument("--strategy", choices=OVERRUN_STRATEGIES, default="queue")
    ap.add_argument("--cpu", type=int, default=None, help="pin to this CPU")
    ap.add_argument("--priority", type=int, default=70, help="SCHED_FIFO priority")
    args = ap.parse_args(argv)
    prepare_realtime(args.cpu, priority=args.priority)
    print("ready", flush=True)
    if sys.stdin.readline().strip() != "go":
        return 1
    print(json.dumps(measure_floor(args.rate, args.seconds, args.strategy, args.cpu)),
          flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
