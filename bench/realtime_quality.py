"""Real-time quality of ``hil-run`` per loop rate, with and without a CPU hog.

    python -m bench.realtime_quality [--rates 1000,2000,5000,10000] [--duration 60]

Each run is a real ``hil-run`` (plant FMU stepped by fmpy, the ECU its own process over UDP
multicast on loopback, ISO 8608 class C road, MR damper, estimated sensors). Per run: tick
lateness p50/p99/p99.9/max [us], overruns per 10,000 ticks, task execution time p50/p99 [us],
ECU turnaround inside the ECU and the bus round trip seen by the bench (sensor frame sent ->
command received) p50/p99 [us], age of the command at use p50/p99 [us], CPU use of the bench
and ECU processes [% of one core]. Each run is the default ``hil-run`` (progress line on) and
measures the machine's floor around it (``--floor``: a bare loop half as long as the run right
before it and one right after it, same rate, CPU and priority; and on the ECU's CPU at its
priority at the same time). The sustainable rate is the highest rate whose run completed with no
failsafe tick, no ECU failsafe entry and at most the floor's overruns + 1 per 10,000 ticks.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

from bench.common import (
    bench_cpu,
    hist_log_us,
    load_average,
    pct,
    run_hil,
    stalls,
    start_hog,
)
from bench.report import held_up_text, skip_text, steal_text_of
from hil.loop.scheduler import OVERRUN_STRATEGIES
from hil.record.verdict import degradation_reasons
from rt_process import cpu_times

GOAL_OVERRUNS_PER_10K = 1.0  # per 10,000 ticks, above the machine's floor at the same rate
GOAL_P99_US_AT_1K = 100.0
BITRATE = 1_000_000  # UDP multicast has no bit rate; this keeps the bus-load check quiet


def hil_args(rate: float, duration: float, hog: bool, damper: str, sensors: str,
             road: str = "iso8608", floor: bool = False, strategy: str = "queue") -> list[str]:
    """The ``hil-run`` options of one benchmark run (``hog``: hil-run's own ``--cpu-hog``;
    ``floor``: the machine's floor, half the run's length before it and half after it;
    ``strategy``:
    ``--overrun-strategy``)."""
    args = ["--road", road, "--duration", f"{duration:g}", "--rate", f"{rate:g}",
            "--damper", damper, "--sensors", sensors, "--bitrate", str(BITRATE),
            "--force-bus-load", "--compare", "none", "--no-plots",
            "--overrun-strategy", strategy]
    args += ["--floor", f"{duration / 2:g}"] if floor else []  # half before, half after
    return args + (["--cpu-hog"] if hog else [])


def _run_hil_with_hog(rate: float, duration: float, hog: bool, folder: Path, damper: str,
                      sensors: str, hog_mode: str, cpu, strategy: str, sample_cpu: bool):
    """One ``hil-run`` at rate [Hz] for duration [s], with our own busy process on ``cpu``
    while it runs when ``hog`` and ``hog_mode == "own"``. Its processes are sampled (CPU
    use) only when ``sample_cpu``: reading /proc of the running bench and ECU was suspected
    of stalling them, which later passes without it did not bear out (bench/findings.md);
    off, the runs are left alone."""
    own = start_hog(cpu) if hog and hog_mode == "own" else None
    try:
        return run_hil(hil_args(rate, duration, hog and hog_mode == "hil", damper, sensors,
                                floor=True, strategy=strategy),
                       folder, timeout_s=max(120.0, 6 * duration + 60),
                       sample_period_s=0.5 if sample_cpu else None)
    finally:
        if own is not None:
            own.kill()
            own.wait()


def _summary_figures(run, rate: float, duration: float, hog: bool, hog_mode: str,
                     load_before: float) -> dict:
    """The figures taken from the run's summary: timing [us], frames, CPU [%], setup."""
    s = run.summary
    rt = s.get("realtime") or {}
    can_part = s.get("can") or {}
    ecu = s.get("ecu") if isinstance(s.get("ecu"), dict) else {}
    ta_ecu = (ecu or {}).get("turnaround_ms") or {}
    ta_bus = can_part.get("turnaround_us") or {}
    return {"rate_hz": rate, "cpu_hog": hog, "hog_mode": hog_mode if hog else None,
            "duration_s": duration,
            "status": s.get("status"), "load_before": round(load_before, 2),
            "verdict_reasons": (s.get("verdict") or {}).get("reasons"),
            # what degraded the run besides its overrun count (which the floor rule judges)
            "degraded_besides_overruns": degradation_reasons(s, math.inf),
            "ticks": rt.get("ticks"), "overruns": rt.get("overruns"),
            "overruns_per_10k": rt.get("overruns_per_10k"),
            "lateness_us": rt.get("lateness_us"), "exec_us": rt.get("exec_us"),
            "floor": rt.get("floor"), "failsafe_ticks": can_part.get("failsafe_ticks"),
            "overrun_strategy": rt.get("overrun_strategy"),
            "skipped_instants": rt.get("skipped_instants"),
            "longest_skip_s": rt.get("longest_skip_s"),
            "ecu_failsafe_entries": (ecu or {}).get("failsafe_entries"),
            "ecu_failsafe_entries_held_up": (ecu or {}).get("failsafe_entries_held_up"),
            "ecu_held_up": (ecu or {}).get("held_up"),
            "ecu_not_run": (ecu or {}).get("not_run"),
            "ecu_held_up_max_ms": (ecu or {}).get("held_up_max_ms"),
            "bench_silences": rt.get("silences"),
            "platform_s": rt.get("platform_s"),
            "ecu_turnaround_us": {
                "p50": _ms_to_us(ta_ecu.get("median")), "p99": _ms_to_us(ta_ecu.get("p99"))},
            "bus_round_trip_us": ta_bus or None,
            "frames_sent": can_part.get("frames_sent"),
            "frames_received": can_part.get("frames_received"),
            "cpu_percent": {"bench": run.cpu_percent("bench"),
                            "ecu": run.cpu_percent("ecu")},
            "setup": s.get("realtime_setup")}


def _cmd_age_us(run) -> dict | None:
    """p50/p99 age [us] of the ECU command when the bench used it; None if not recorded."""
    try:
        age = run.channel("cmd_age") * 1e6
        age = age[np.isfinite(age)]
        p50, p99 = pct(age, (50, 99))
        return {"p50": round(p50, 1), "p99": round(p99, 1)}
    except (OSError, KeyError, ValueError):
        return None


def _lateness_figures(run, rate: float) -> dict:
    """Log histogram of the tick lateness and the stalls at rate [Hz] (None if no timing)."""
    try:
        timing = run.timing()
        hist = hist_log_us(timing["lateness_ns"])
        return {"lateness_hist": hist,
                "stalls": stalls(timing["lateness_ns"], timing["exec_ns"], round(1e9 / rate))}
    except (OSError, KeyError):
        return {"lateness_hist": None, "stalls": None}


def measure_run(rate: float, duration: float, hog: bool, folder: Path, damper: str = "mr",
                sensors: str = "estimated", hog_mode: str = "own",
                strategy: str = "queue", sample_cpu: bool = False) -> dict:
    """One ``hil-run`` at rate [Hz] for duration [s]; its figures as a flat dict.

    ``hog_mode`` ``own``: the benchmark starts a busy SCHED_OTHER process on the bench's CPU
    before the run; ``hil``: hil-run's ``--cpu-hog`` (see the note in docs/benchmarks.md).
    """
    la = load_average()
    cpu = bench_cpu()
    before = cpu_times(cpu)
    run = _run_hil_with_hog(rate, duration, hog, folder, damper, sensors, hog_mode, cpu,
                            strategy, sample_cpu)
    after = cpu_times(cpu)
    out = _summary_figures(run, rate, duration, hog, hog_mode, la[0])
    out["cmd_age_us"] = _cmd_age_us(run)
    out.update(_lateness_figures(run, rate))
    if before and after:  # over the whole hil-run process, start-up included
        out["bench_cpu_times_s"] = {k: round(after[k] - before[k], 2)
                                    for k in ("steal", "softirq", "irq", "idle")}
    return out


def _ms_to_us(v: float | None) -> float | None:
    return None if v is None else round(1e3 * v, 1)


def meets_floor_rule(r: dict) -> bool:
    """The run reached its end with no failsafe tick, no ECU failsafe entry and at most its
    floor's overruns + ``GOAL_OVERRUNS_PER_10K`` per 10,000 ticks. A run that hil-run calls
    degraded for its overruns alone (over its own limit, 100 per 10,000, on a machine whose
    floor is above it) is judged by the floor; degraded for anything else, it fails."""
    floor = r.get("floor") or {}
    only_overruns = r["status"] == "degraded" and r.get("degraded_besides_overruns") == []
    if (r["status"] != "completed" and not only_overruns) or r["overruns_per_10k"] is None \
            or not floor:
        return False
    return (r.get("failsafe_ticks") == 0 and r.get("ecu_failsafe_entries") == 0
            and r["overruns_per_10k"] <= floor["overruns_per_10k"] + GOAL_OVERRUNS_PER_10K)


def sustainable_rate(runs: list[dict], hog: bool = False,
                     strategy: str = "queue") -> float | None:
    """Highest rate whose run with ``strategy`` meets :func:`meets_floor_rule`."""
    ok = [r["rate_hz"] for r in runs if r["cpu_hog"] == hog and meets_floor_rule(r)
          and r.get("overrun_strategy", "queue") == strategy]
    return max(ok) if ok else None


def measure(rates: list[float], duration: float, hogs: tuple[bool, ...] = (False, True),
            workdir: Path | None = None, damper: str = "mr", sensors: str = "estimated",
            hog_mode: str = "own", before_run=None, say=print,
            strategies: tuple[str, ...] = ("queue",), sample_cpu: bool = False) -> dict:
    """Every (rate, hog, overrun strategy) run, the strategies of one rate back to back; the
    sustainable rates and the 1 kHz goals (of the first strategy, the default queue).

    ``before_run()`` (e.g. a wait for a calm machine) runs before each run; what it returns
    is kept with the run as ``calm``.
    """
    tmp = None
    if workdir is None:
        tmp = tempfile.TemporaryDirectory(prefix="bench-rt-")
        workdir = Path(tmp.name)
    runs = []
    try:
        for hog in hogs:
            for rate in rates:
                for strategy in strategies:
                    calm = before_run() if before_run else None
                    say(f"realtime_quality: {rate:g} Hz, {duration:g} s, {strategy}"
                        + (", CPU hog" if hog else "") + " ...")
                    r = measure_run(rate, duration, hog,
                                    Path(workdir) / f"r{rate:g}_{int(hog)}_{strategy}",
                                    damper, sensors, hog_mode, strategy, sample_cpu)
                    r["calm"] = calm
                    say("  " + row_text(r))
                    runs.append(r)
    finally:
        if tmp is not None:
            tmp.cleanup()
    return {"runs": runs, "damper": damper, "sensors": sensors,
            "strategies": list(strategies)} | judged(runs, strategies)


def _best(rates: list[float | None]) -> float | None:
    known = [r for r in rates if r is not None]
    return max(known) if known else None


def judged(runs: list[dict], strategies: list[str]) -> dict:
    """The goals over ``runs``: the sustainable rate (the highest under any of
    ``strategies``; each one's apart), with the CPU hog, and the 1 kHz goal of the first
    strategy (hil-run's default comes first)."""
    by_strategy = {s: sustainable_rate(runs, False, s) for s in strategies}
    hogged = any(r["cpu_hog"] for r in runs)
    res = {"sustainable_rate_hz": _best(list(by_strategy.values())),
           "sustainable_rate_hz_hog": (_best([sustainable_rate(runs, True, s)
                                              for s in strategies]) if hogged else None),
           "sustainable_rate_hz_by_strategy": by_strategy}
    one_k = [r for r in runs if r["rate_hz"] == 1000 and not r["cpu_hog"]
             and r["overrun_strategy"] == strategies[0]]
    if one_k:
        r = one_k[0]
        res["goal_1k"] = {
            "p99_us": r["lateness_us"]["p99"],
            "p99_met": r["lateness_us"]["p99"] <= GOAL_P99_US_AT_1K,
            "overruns_per_10k": r["overruns_per_10k"],
            "floor_overruns_per_10k": (r.get("floor") or {}).get("overruns_per_10k"),
            "steal_run_floor": steal_text_of(r),
            "overruns_met": meets_floor_rule(r)}
    return res


def _status_text(r: dict) -> str:
    """The run's status, with the verdict's reasons when it was not completed."""
    reasons = r.get("verdict_reasons")
    return f"{r['status']} ({'; '.join(reasons)})" if reasons else str(r["status"])


def row_text(r: dict) -> str:
    """One line of figures of a run."""
    lat, ex = r["lateness_us"] or {}, r["exec_us"] or {}
    ta, age, cpu = r["ecu_turnaround_us"], r["cmd_age_us"] or {}, r["cpu_percent"]
    bus = r["bus_round_trip_us"] or {}
    return (f"{r['rate_hz']:>6g} Hz{' hog' if r['cpu_hog'] else '    '} "
            f"lateness p50/p99/p99.9/max {lat.get('p50')}/{lat.get('p99')}/{lat.get('p999')}/"
            f"{lat.get('max')} us, overruns {r['overruns']} ({r['overruns_per_10k']}/10k), "
            f"exec p50/p99 {ex.get('p50')}/{ex.get('p99')} us, ECU turnaround p50/p99 "
            f"{ta['p50']}/{ta['p99']} us, bus round trip p50/p99 {bus.get('p50')}/"
            f"{bus.get('p99')} us, cmd age p50/p99 {age.get('p50')}/{age.get('p99')} us, "
            f"CPU bench/ECU {cpu['bench']}/{cpu['ecu']} %, floor overruns "
            f"{(r.get('floor') or {}).get('overruns_per_10k')}/10k, steal run/floor "
            f"{steal_text_of(r)} s, failsafe ticks "
            f"{r.get('failsafe_ticks')}, ECU failsafe entries {r.get('ecu_failsafe_entries')}"
            f"{f' ({held_up_text(r)})' if held_up_text(r) else ''}, "
            f"{r.get('overrun_strategy')}{f', skipped {skip_text(r)}' if skip_text(r) else ''}, "
            f"{_status_text(r)}, "
            f"load {r['load_before']}")


def main(argv: list[str] | None = None) -> int:
    """Run the real-time quality matrix and print it (``--json`` also writes it)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rates", default="1000,2000,5000,10000",
                    help="comma-separated loop rates [Hz]")
    ap.add_argument("--duration", type=float, default=60.0, help="seconds per run")
    ap.add_argument("--hog", choices=("both", "off", "only"), default="both",
                    help="runs with the CPU hog: both (default), off, only")
    ap.add_argument("--hog-mode", choices=("own", "hil"), default="own",
                    help="own: a SCHED_OTHER busy process on the bench CPU started by this "
                         "script (default); hil: hil-run --cpu-hog")
    ap.add_argument("--damper", default="mr", choices=("mr", "ideal", "passive"))
    ap.add_argument("--sensors", default="estimated", choices=("estimated", "ideal"))
    ap.add_argument("--overrun-strategies", default="queue",
                    help="comma-separated hil-run --overrun-strategy values, each run at every "
                         f"rate back to back ({', '.join(OVERRUN_STRATEGIES)}; default queue)")
    ap.add_argument("--sample-cpu", action="store_true",
                    help="sample the processes' CPU use while they run (disturbs them: "
                         "see docs/benchmarks.md)")
    ap.add_argument("--workdir", type=Path, help="keep the run folders here")
    ap.add_argument("--json", type=Path, help="write the figures to this file")
    args = ap.parse_args(argv)
    rates = [float(r) for r in args.rates.split(",") if r]
    hogs = {"both": (False, True), "off": (False,), "only": (True,)}[args.hog]
    strategies = tuple(s for s in args.overrun_strategies.split(",") if s)
    unknown = [s for s in strategies if s not in OVERRUN_STRATEGIES]
    if unknown or not strategies:
        ap.error(f"--overrun-strategies: unknown {', '.join(unknown) or '(none given)'}; "
                 f"choose from {', '.join(OVERRUN_STRATEGIES)}")
    res = measure(rates, args.duration, hogs, args.workdir, args.damper, args.sensors,
                  args.hog_mode, strategies=strategies, sample_cpu=args.sample_cpu)
    print("sustainable rate (no failsafe, <= the floor's overruns + 1 per 10,000 ticks): "
          + ", ".join(f"{s} {r} Hz" for s, r in res["sustainable_rate_hz_by_strategy"].items())
          + (f"; with the CPU hog: {res['sustainable_rate_hz_hog']} Hz"
             if res.get("sustainable_rate_hz_hog") is not None or True in hogs else ""))
    if "goal_1k" in res:
        g = res["goal_1k"]
        print(f"goal at 1 kHz: p99 {g['p99_us']} us <= 100 us "
              f"{'met' if g['p99_met'] else 'NOT met'}; overruns {g['overruns_per_10k']}/10k "
              f"<= floor {g['floor_overruns_per_10k']}/10k + 1, no failsafe: "
              f"{'met' if g['overruns_met'] else 'NOT met'}")
    if args.json:
        args.json.write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
