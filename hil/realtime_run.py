"""The real-time mode: the plant paced on the wall clock, the ECU across a CAN bus."""

from __future__ import annotations

import os
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from can_protocol import BENCH_STATES, FrameCodec, check_bus_load, loop_bus_load
from can_protocol.errors import BusOverloadError
from hil.bus import choose_bus, open_bus
from hil.config import RunConfig
from hil.ecu_process import EcuProcess
from hil.errors import ConfigError, FmuError, RealtimeAbort
from hil.links import TRUE_VEL_SIGNALS, BusLink
from hil.plant_factory import open_plant
from hil.plant_loop import PlantLoop, channel_layout
from hil.recording import ChannelRecorder, TraceRecorder
from hil.roads import Road
from hil.rt_setup import prepare_realtime, release_realtime
from hil.scheduler import RealtimeScheduler, TickRecord


def _cpus() -> list[int]:
    return sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []


def run_realtime(config: RunConfig, fmu: Path, road: Road, h: float, n_ticks: int,
                 folder: Path, start_values: dict, fmu_params: dict, summary: dict,
                 say: Callable[[str], None]) -> dict:
    """Run ``n_ticks`` real-time ticks; fill ``summary``; return the recorded channels."""
    load = loop_bus_load(config.rate_hz, sensors=config.sensors, bitrate=config.bitrate)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_bus_load(load, force=config.force_bus_load)
    except BusOverloadError as exc:
        raise ConfigError(f"{exc}; use --force-bus-load to run anyway") from None
    for w in caught:
        say(f"warning: {w.message}")
    choice = choose_bus(config.interface, config.channel, config.bitrate,
                        private_group=config.ecu == "spawn")
    say(f"bus: {choice.interface} '{choice.channel}' ({choice.reason}); {load.summary()}")
    summary["can"] = {"interface": choice.interface, "channel": choice.channel,
                      "bitrate": config.bitrate, "bus_load_percent": round(100 * load.load, 2)}
    bus = open_bus(choice)
    codec = FrameCodec()
    trace = TraceRecorder(folder, choice.channel, config.trace_format)
    names, units = channel_layout()
    recorder = ChannelRecorder(folder, names, units, n_ticks)
    cpus = _cpus()
    bench_cpu = cpus[-1] if len(cpus) > 1 else None
    ecu = None
    sched = RealtimeScheduler(config.rate_hz, max_overruns=config.max_overruns)
    link = None
    status = "completed"
    interrupts = None
    try:
        if config.ecu == "spawn":
            ecu = EcuProcess(choice, controller=config.controller, sensors=config.sensors,
                             rate_hz=config.rate_hz, log_path=folder / "ecu.log",
                             summary_path=folder / "ecu_summary.json",
                             extra_args=["--failsafe-current", str(config.failsafe_current),
                                         "--watchdog-ms", str(config.watchdog_s * 1e3)]
                             + ([] if config.damper == "mr" else ["--no-mr-model"]))
            say(f"ECU process {ecu.proc.pid}: {ecu.wait_ready()}")
            if len(cpus) > 1:
                try:
                    os.sched_setaffinity(ecu.proc.pid, {cpus[0]})
                except OSError:
                    pass
        else:
            say(f"waiting for an external ECU on {choice.interface} '{choice.channel}' ...")
        plant, binding = open_plant(fmu, config.mapping)
        with plant:
            plant.initialize(0.0, {**binding.parameters, **start_values}, stop_time=n_ticks * h)
            c_passive = fmu_params.get("c_passive", 1600.0)
            link = BusLink(bus, codec, trace, config.sensors == "ideal",
                           config.failsafe_current, c_passive, config.watchdog_s)
            needs = frozenset(TRUE_VEL_SIGNALS) if config.sensors == "ideal" else frozenset()
            loop = PlantLoop(plant, road.height, link, recorder, h,
                             flush_every=max(1, round(0.1 / h)), on_flush=trace.flush,
                             binding=binding, needs=needs)
            link.start(loop.initial_outputs(), 0.0, waiting_note=lambda: say(
                "still waiting for the ECU's first command ..."))
            notes = prepare_realtime(bench_cpu) if config.realtime_setup else []
            summary["realtime_setup"] = notes
            for note in notes:
                say(f"real time: {note}")
            task = _make_task(loop, link, sched, config, n_ticks, h, say)
            from hil.run import _Interrupts

            with _Interrupts() as interrupts:
                interrupts.stop = lambda: setattr(sched, "stop_requested", True)
                try:
                    sched.run(n_ticks, task)
                    if interrupts.count:
                        status = "interrupted"
                except KeyboardInterrupt:
                    status = "interrupted"
                except RealtimeAbort as exc:
                    status, summary["stop_reason"] = "aborted", str(exc)
                except FmuError as exc:
                    status, summary["stop_reason"] = "stopped", str(exc)
                finally:
                    if config.realtime_setup:
                        release_realtime()
            try:
                link.send_status({"bench_state": BENCH_STATES["done"],
                                  "sim_time": min(loop.last_t, 16777.0),
                                  "overruns": min(sched.record.overruns, 65535),
                                  "cmd_e2e_errors": 0})
            except Exception:  # noqa: BLE001 - the bus may be gone; the run is over anyway
                pass
    finally:
        recorder.close()
        trace.close()
        ecu_summary = ecu.stop() if ecu is not None else None
        bus.shutdown()
        _fill_summary(summary, status, interrupts, sched.record, link, codec, trace,
                      ecu_summary, config.rate_hz, h)
        sys.stderr.write("\n") if not config.quiet and sys.stderr.isatty() else None
    data = {n: recorder.column(n) for n in names}
    rec = sched.record
    if rec is not None:
        np.savez(folder / "timing.npz", lateness_ns=rec.lateness_ns[: rec.ticks],
                 exec_ns=rec.exec_ns[: rec.ticks])
    return data


def _make_task(loop: PlantLoop, link: BusLink, sched: RealtimeScheduler, config: RunConfig,
               n_ticks: int, h: float, say: Callable[[str], None]) -> Callable[[int], None]:
    status_every = max(1, round(0.1 / h))
    progress_every = max(1, round(0.5 / h))
    tty = sys.stderr.isatty()
    running = BENCH_STATES["running"]

    def task(k: int) -> None:
        loop.tick(k)
        if k % status_every == 0:
            rec = sched.record
            link.send_status({"bench_state": running, "sim_time": min(loop.last_t, 16777.0),
                              "overruns": min(rec.overruns, 65535), "cmd_e2e_errors": 0})
        if not config.quiet and k % progress_every == 0 and k:
            rec = sched.record
            window = rec.lateness_ns[max(0, k - progress_every):k]
            p99 = float(np.percentile(window, 99)) / 1e3 if window.size else 0.0
            line = (f"t = {loop.last_t:7.2f} / {n_ticks * h:.2f} s  overruns {rec.overruns}  "
                    f"lateness p99 {p99:6.1f} us  failsafe ticks {link.stats.failsafe_ticks}")
            if tty:
                sys.stderr.write("\r" + line)
                sys.stderr.flush()
            elif k % (progress_every * 4) == 0:
                say(line)

    return task


def _fill_summary(summary: dict, status: str, interrupts: object, rec: TickRecord | None,
                  link: BusLink | None, codec: FrameCodec, trace: TraceRecorder,
                  ecu_summary: dict | None, rate_hz: float, h: float) -> None:
    summary["status"] = status
    if interrupts is not None and getattr(interrupts, "at_wall", None):
        summary["interrupted_at"] = time.strftime("%Y-%m-%dT%H:%M:%S",
                                                  time.localtime(interrupts.at_wall))
    if rec is not None:
        summary["realtime"] = {
            "rate_hz": rate_hz,
            "ticks": rec.ticks,
            "sim_time_s": rec.ticks * h,
            "overruns": rec.overruns,
            "overruns_per_10k": round(1e4 * rec.overruns / rec.ticks, 3) if rec.ticks else 0,
            "lateness_us": rec.lateness_stats_us(),
            "exec_us": rec.exec_stats_us(),
        }
    can_part = summary.setdefault("can", {})
    if link is not None:
        st = link.stats
        ta = np.asarray(st.turnaround_s, float) * 1e6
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
    can_part["trace_frames"] = trace.frames
    can_part["trace"] = trace.path.name
    if ecu_summary is not None:
        summary["ecu"] = ecu_summary
