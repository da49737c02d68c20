"""What a real-time run's summary says of its timing, its CAN traffic, its ECU and its faults."""

from __future__ import annotations

import time

import numpy as np

from can_protocol import FrameCodec
from hil.config import RunConfig
from hil.ecu_link.bus_link import BusLink
from hil.loop.scheduler import TickRecord
from hil.record.bus_report import reception_report
from hil.record.trace import TraceRecorder


def fill_realtime_summary(summary: dict, stop: dict | None, interrupts: object,
                          rec: TickRecord | None, link: BusLink | None, session: object,
                          config: RunConfig, events: list[dict], h: float) -> None:
    """The stop (who, why, when), timing, CAN counts, the ECU's summaries and the faults of a
    real-time run."""
    if stop is not None:
        summary["stop"] = {**stop, "at_s": rec.ticks * h if rec is not None else 0.0}
    if interrupts is not None and getattr(interrupts, "at_wall", None):
        summary["interrupted_at"] = time.strftime("%Y-%m-%dT%H:%M:%S",
                                                  time.localtime(interrupts.at_wall))
        if rec is not None:
            summary["interrupted_at_sim_s"] = rec.ticks * h
    if rec is not None:
        summary["realtime"] = _timing(rec, config, h)
    _can_part(summary, link, session.codec, session.trace)
    if link is not None:
        summary["can"].update(reception_report(link, session.codec, session.trace,
                                               session.monitor_counts, session.socket_drops))
    ecu_summaries = session.ecu_summaries
    if session.ecus.unexpected_exits:
        summary["ecu_exits"] = list(session.ecus.unexpected_exits)
    alive = [s for s in ecu_summaries if s is not None]
    if alive:
        summary["ecu"] = alive[-1] if len(ecu_summaries) == 1 else ecu_summaries
    refused = link.refusals.to_json(alive) if link is not None else None
    if refused:
        summary["ecu_refused"] = refused
    if config.faults.active and link is not None:
        summary["faults"] = _faults(link, session.codec, ecu_summaries, config, events, rec)


#: The most bench silences a summary lists one by one.
SILENCES_LISTED = 20


def bench_silences(rec: TickRecord, watchdog_s: float, h: float) -> dict:
    """The gaps between the starts of consecutive ticks (each sends one Sensors frame) of at
    least ``watchdog_s`` [s]: about that long the ECU had no frame, enough for its watchdog
    (the same time) to trip. Each gap splits into the tick before it (``in_tick_ms``: its
    task, e.g. waiting for a late ECU) and the time between that tick's end and the next
    start (``between_ticks_ms``: the bench asleep or spinning, held by its platform past the
    deadline); ``ran_ms`` is how long the loop thread ran on a CPU in the gap (its CPU time):
    far less than the gap, and the thread was waiting or held by the OS or the hypervisor,
    not busy; about the gap, and it was busy or its (virtual) CPU stopped under it (a VM's
    host that does not run the vCPU is charged to the thread running on it, when the guest's
    steal clock does not see it). ``at_s``: simulated time [s] of the tick after the gap."""
    n = rec.ticks
    out = {"threshold_ms": round(1e3 * watchdog_s, 3), "count": 0, "longest_ms": 0.0,
           "listed": []}
    if n < 2:
        return out
    late = rec.lateness_ns[:n].astype(np.int64)
    deadline = rec.period_ns * (np.arange(n, dtype=np.int64)
                                + np.cumsum(rec.dropped[:n].astype(np.int64)))
    start = deadline + late  # [ns] from tick 0's deadline
    gap = np.diff(start)
    over = np.flatnonzero(gap >= round(watchdog_s * 1e9))
    out["count"] = int(over.size)
    if over.size:
        out["longest_ms"] = round(float(gap[over].max()) / 1e6, 3)
    ran = np.diff(rec.cpu_ns[:n]) if rec.cpu_ns.size >= n else None
    for i in over[:SILENCES_LISTED]:
        in_tick = int(rec.exec_ns[i])
        entry = {"at_s": round((i + 1) * h, 6), "ms": round(gap[i] / 1e6, 3),
                 "in_tick_ms": round(in_tick / 1e6, 3),
                 "between_ticks_ms": round((gap[i] - in_tick) / 1e6, 3)}
        if ran is not None:
            entry["ran_ms"] = round(int(ran[i]) / 1e6, 3)
        out["listed"].append(entry)
    return out


def _timing(rec: TickRecord, config: RunConfig, h: float) -> dict:
    return {
        "rate_hz": config.rate_hz,
        "ticks": rec.ticks,
        "sim_time_s": rec.ticks * h,
        "overruns": rec.overruns,
        "overruns_per_10k": round(1e4 * rec.overruns / rec.ticks, 3) if rec.ticks else 0,
        "overrun_strategy": config.overrun_strategy,
        "skipped_instants": rec.skipped,
        "behind_wall_clock_s": round(rec.skipped / config.rate_hz, 6),
        "longest_skip_s": round(rec.longest_skip / config.rate_hz, 6),
        "lateness_us": rec.lateness_stats_us(),
        "exec_us": rec.exec_stats_us(),
        "silences": bench_silences(rec, config.watchdog_s, h),
    }


def _can_part(summary: dict, link: BusLink | None, codec: FrameCodec,
              trace: TraceRecorder) -> None:
    can_part = summary.setdefault("can", {})
    if link is not None:
        st = link.stats
        ta = st.turnaround_s[: st.turnaround_n] * 1e6
        can_part.update({
            "frames_sent": st.frames_sent, "frames_received": st.frames_received,
            "commands_used": st.commands_used, "watchdog_trips": st.watchdog_trips,
            "failsafe_ticks": st.failsafe_ticks,
            "turnaround_us": ({"p50": round(float(np.percentile(ta, 50)), 1),
                               "p99": round(float(np.percentile(ta, 99)), 1)}
                              if ta.size else None),
            "last_ecu_status": st.ecu_status,
        })
    can_part["e2e"] = codec.counters
    can_part["saturated"] = dict(codec.saturated)
    can_part["trace_frames"] = trace.frames
    can_part["trace"] = trace.path.name


def _faults(link: BusLink, codec: FrameCodec, ecu_summaries: list[dict | None],
            config: RunConfig, events: list[dict], rec: TickRecord | None) -> dict:
    injected = {"to_ecu": link.tx_faults.counts if link.tx_faults else None,
                "to_bench": link.rx_faults.counts if link.rx_faults else None}
    if config.faults.freeze_sensors_at is not None:
        events.append({"t": config.faults.freeze_sensors_at, "fault": "sensors frozen",
                       "for_s": config.faults.freeze_for})
    return {
        "plan": vars(config.faults),
        "events": sorted(events, key=lambda e: e["t"]),
        "injected_frames": injected,
        "bench_detected": {"command_e2e": codec.counters.get("CurrentCommand"),
                           "watchdog_trips": link.stats.watchdog_trips,
                           "failsafe_events": link.stats.failsafe_events,
                           "overruns": rec.overruns if rec else None},
        "ecu_detected": [None if s is None else {
            "e2e": s.get("e2e"), "failsafe_entries": s.get("failsafe_entries"),
            "failsafe_entries_held_up": s.get("failsafe_entries_held_up"),
            "held_up": s.get("held_up"), "not_run": s.get("not_run"),
            "failsafe_exits": s.get("failsafe_exits")} for s in ecu_summaries],
    }
