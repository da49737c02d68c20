"""The real-time mode: the plant paced on the wall clock, the ECU across a CAN bus.

:func:`run_realtime` opens a :class:`RealtimeSession` (bus, trace, recorder, ECU processes),
starts the plant and the link, runs the ticks under the scheduler and the interrupt handler,
and fills the summary, whatever happens. The task that runs each tick is built by
:func:`make_task`; what the summary says of the run is :mod:`hil.record.realtime_summary`.
"""

from __future__ import annotations

import datetime as _dt
import os
import time
import warnings
from collections.abc import Callable

import can
import numpy as np

from can_protocol import (
    FrameCodec,
    check_bus_load,
    load_database,
    loop_bus_load,
)
from can_protocol.bus_options import CanBusOptions
from can_protocol.busload import BusLoad
from can_protocol.errors import BusOverloadError
from can_protocol.signals import TRUE_VEL_SIGNALS
from can_protocol.transport import socket_drops
from hil.config import RunConfig
from hil.ecu_link.bus_choice import BusChoice, choose_bus, open_bus
from hil.ecu_link.bus_link import BusLink
from hil.ecu_link.command_checks import ReceptionPolicy
from hil.ecu_link.ecu_process import ECU_PRIORITY, EcuSupervisor
from hil.ecu_link.fault_injection import start_cpu_hog
from hil.errors import ConfigError, FmuError, RealtimeAbort
from hil.loop.floor import CpuTimes, FloorPhase, FloorProbe, floor_phase, floor_summary
from hil.loop.idle import IdleWriter
from hil.loop.interrupts import Interrupts, deferred_interrupts, stop_words
from hil.loop.plan import RunPlan
from hil.loop.progress import ProgressLine
from hil.loop.realtime_task import WAIT_SHARE_OF_WATCHDOG, heartbeat, make_task
from hil.loop.scheduler import RealtimeScheduler
from hil.loop.tick import PlantLoop, channel_layout
from hil.plant.factory import open_plant, start_values_for
from hil.record.bus_monitor import BusMonitor
from hil.record.channels import ChannelRecorder, run_metadata
from hil.record.realtime_summary import fill_realtime_summary
from hil.record.summary import set_phase
from hil.record.trace import TraceRecorder, trace_channel_name
from hil.sensors import front_end_for, report_sensors, sensors_part
from rt_process import prepare_realtime, release_realtime

Say = Callable[[str], None]


def _cpus() -> list[int]:
    return sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []


def check_loop_bus_load(config: RunConfig, bus: CanBusOptions, say: Say) -> BusLoad:
    """The bus load of the run's frames on ``bus`` (CAN FD ones at its data bit rate);
    ConfigError above 100 % unless forced."""
    load = loop_bus_load(config.rate_hz, sensors=config.sensors, bitrate=bus.nominal_bitrate,
                         secured=config.secoc_key is not None, fd=bus.fd,
                         data_bitrate=bus.data_phase_bitrate,
                         bitrate_switch=bus.bitrate_switch)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_bus_load(load, force=config.force_bus_load)
    except BusOverloadError as exc:
        raise ConfigError(f"{exc}; use --force-bus-load to run anyway") from None
    for w in caught:
        say(f"warning: {w.message}")
    return load


class RealtimeSession:
    """What a real-time run holds open: bus, trace, recorder, ECU processes, a CPU hog.

    ``close`` releases all of it and is safe after any failure.
    """

    def __init__(self, plan: RunPlan, summary: dict, say: Say):
        config = plan.config
        self.codec = FrameCodec(load_database(config.dbc)) if config.dbc else FrameCodec()
        self.choice: BusChoice = plan.bus or choose_bus(
            config.bus_options(), private_group=config.ecu == "spawn",
            needs_fd=config.secoc_key is not None)
        options = self.choice.options
        load = check_loop_bus_load(config, options, say)
        self.codec.frame_format = options.frame_format()
        fd = (" CAN FD" + (" with bit rate switch" if options.bitrate_switch else "")
              if options.fd else "")
        say(f"bus: {self.choice.interface} '{self.choice.channel}'{fd} ({self.choice.reason})"
            f"; {load.summary()}")
        if self.choice.unchecked:
            say(f"bus: note: python-can's '{self.choice.interface}' bus class reads its own "
                f"keyword arguments; {', '.join(self.choice.unchecked)} handed over unchecked")
        summary["can"] = {**self.choice.to_json(),
                          "bus_load_percent": round(100 * load.load, 2)}
        self.bus: can.BusABC = open_bus(self.choice)
        trace_name = trace_channel_name(self.choice.interface, self.choice.channel,
                                        config.trace_channel)
        self.trace = TraceRecorder(plan.folder, trace_name, config.trace_format,
                                   database=config.dbc)
        names, units = channel_layout()
        self.recorder = ChannelRecorder(plan.folder, names, units, plan.n_ticks,
                                        metadata=run_metadata(config, plan.fmu,
                                                              plan.road.describe(), "realtime"),
                                        csv=config.channels_csv)
        cpus = _cpus()
        self.bench_cpu = cpus[-1] if len(cpus) > 1 else None
        self.ecus = EcuSupervisor(config, self.choice, plan.folder,
                                  cpus[0] if len(cpus) > 1 else None, plan.fmu_params)
        self.monitor = (BusMonitor(options, plan.folder,
                                   full_trace=config.full_trace, trace_channel=trace_name,
                                   cpu=cpus[0] if len(cpus) > 1 else None)
                        if config.bus_monitor else None)
        self.monitor_counts: dict | None = None
        self.socket_drops: int | None = None
        self.hog = None
        self.ecu_summaries: list[dict | None] = []

    def start_ecu(self, config: RunConfig, say: Say) -> None:
        """Spawn the ECU process and wait for it, or announce the wait for an external one."""
        if config.ecu == "spawn":
            ecu = self.ecus.spawn()
            say(f"ECU process {ecu.proc.pid}: {ecu.wait_ready(config.ecu_start_timeout_s)}")
        else:
            say(f"waiting for an external ECU on {self.choice.interface} "
                f"'{self.choice.channel}' ...")
        if self.monitor is not None and not self.monitor.wait_ready(config.ecu_start_timeout_s):
            say("warning: the bus monitor did not start (see bus_monitor.log); frames the "
                "bench does not consume are not counted")

    def close(self, t0_wall_s: float | None = None) -> None:
        """Stop the hog and the ECU, close the files (their MDF4 start time ``t0_wall_s``,
        the wall time of tick 0's deadline, when the ticks started) and the bus."""
        if self.hog is not None:
            self.hog.kill()
            self.hog.wait()
        if t0_wall_s is not None:
            self.recorder.t0_wall_s = self.trace.t0_wall_s = t0_wall_s
        self.recorder.close()
        self.trace.close()
        self.ecu_summaries = self.ecus.stop()
        if self.monitor is not None:
            self.monitor_counts = self.monitor.stop()
        self.socket_drops = socket_drops(self.bus)
        self.bus.shutdown()


def run_realtime(plan: RunPlan, summary: dict, say: Say) -> dict:
    """Run ``plan.n_ticks`` real-time ticks; fill ``summary``; return the recorded channels."""
    config = plan.config
    with deferred_interrupts(reraise=False) as held:  # all of it open, for close to release
        session = RealtimeSession(plan, summary, say)
    sched = RealtimeScheduler(config.rate_hz, max_overruns=config.max_overruns,
                              strategy=config.overrun_strategy)
    state: dict = {"stop": None, "link": None, "interrupts": None, "floor": {},
                   "cpu_times": CpuTimes({"bench": session.bench_cpu,
                                          "ecu": session.ecus.cpu if config.ecu == "spawn"
                                          else None})}
    events: list[dict] = []
    set_phase(plan.folder, summary, "start-up")
    try:
        if held.first is not None:  # Ctrl-C as the session opened
            raise held.first
        session.start_ecu(config, say)
        _run_plant(plan, session, sched, state, events, summary, say)
    except BaseException:  # Ctrl-C included: the ECU stopped, the files closed, then raised
        with deferred_interrupts(reraise=False):
            _close_session(plan, session, sched, state, events, summary, say)
        raise
    with deferred_interrupts():  # a Ctrl-C while closing comes after the close
        _close_session(plan, session, sched, state, events, summary, say)
    return {n: session.recorder.column(n) for n in session.recorder.names}


def _close_session(plan: RunPlan, session: RealtimeSession, sched: RealtimeScheduler,
                   state: dict, events: list[dict], summary: dict, say: Say) -> None:
    """Close the session and fill the summary's real-time part from what it counted."""
    config = plan.config
    session.close(sched.t0_wall_s)
    fill_realtime_summary(summary, state["stop"], state["interrupts"], sched.record,
                          state["link"], session, config, events, plan.h)
    if "realtime" in summary:
        summary["realtime"]["platform_s"] = state["cpu_times"].figures()
        if sched.t0_wall_s is not None:  # the MDF4 files' start time
            summary["realtime"]["t0_utc"] = _dt.datetime.fromtimestamp(
                sched.t0_wall_s, tz=_dt.UTC).isoformat(timespec="microseconds")
    if state.get("floor") and "realtime" in summary:
        summary["realtime"]["floor"] = floor_summary(state["floor"], config.rate_hz)
    report_sensors(summary, sensors_part(state.get("sensors")), say)
    rec = sched.record
    if rec is not None:
        np.savez(plan.folder / "timing.npz", lateness_ns=rec.lateness_ns[: rec.ticks],
                 exec_ns=rec.exec_ns[: rec.ticks], dropped_instants=rec.dropped[: rec.ticks],
                 thread_cpu_ns=rec.cpu_ns[: rec.ticks])


def _run_plant(plan: RunPlan, session: RealtimeSession, sched: RealtimeScheduler, state: dict,
               events: list[dict], summary: dict, say: Say) -> None:
    """Open the plant, set up real time, start the link, run the ticks. The order keeps a
    clean start clean: the real-time set-up (mlockall takes tens of ms) comes before the
    first Sensors frame, and the first tick follows that frame within the scheduler's start
    delay, well inside the ECU's watchdog."""
    config = plan.config
    plant, binding = open_plant(plan.fmu, config.mapping)
    with plant:
        plant.initialize(0.0, {**binding.parameters,
                               **start_values_for(plant, plan.start_values, binding.notes)},
                         stop_time=plan.n_ticks * plan.h)
        link = BusLink(session.bus, session.codec, session.trace, config.sensors == "ideal",
                       config.failsafe_current, plan.c_passive, config.watchdog_s,
                       config.faults, capacity=plan.n_ticks + 64,
                       policy=ReceptionPolicy.for_run(plan.fmu_params, plan.h,
                                                      config.secoc_key,
                                                      config.secoc_readable_key_ok,
                                                      ecu_period_s=config.ecu_period_s))
        state["link"] = link
        needs = frozenset(TRUE_VEL_SIGNALS) if config.sensors == "ideal" else frozenset()
        loop = PlantLoop(plant, plan.road.height, link, session.recorder, plan.h,
                         binding=binding, needs=needs,
                         sensors=front_end_for(plan.sensor_model, plan.h))
        state["sensors"] = loop.sensors
        progress = None if config.quiet else ProgressLine(loop, link, sched, plan.duration, say)
        if progress is not None:
            progress.start()  # before the real-time set-up: it stays an ordinary thread
        try:
            _prepare(plan, session, summary, events, say)
            if config.floor_s > 0:
                state["floor"]["before"] = _measure_floor(plan, session, "before", say)
            task = make_task(loop, link, sched, config, plan.h, session.ecus, events)
            heartbeat(link, loop, sched, "init")  # a real frame, and the status path warmed up
            # last before the ticks: a gap longer than the ECU's watchdog after its first
            # answer would put it into failsafe (and reset its estimator) before tick 0
            readings = loop.start_readings(config.standstill_s)
            link.start(readings[0][1], readings[0][0], waiting_note=lambda: say(
                "still waiting for the ECU's first command ..."))
            _standstill(link, readings[1:], config, plan.h)
            state["cpu_times"].start()
            _run_ticks(sched, task, plan, state, summary,
                       lambda: _after_ticks(plan, session, link, loop, sched, state, say),
                       IdleWriter(session.recorder, session.trace))
        finally:
            if config.realtime_setup:  # also when the start failed (no ECU, Ctrl-C)
                release_realtime()
            if progress is not None:
                progress.stop()


def _prepare(plan: RunPlan, session: RealtimeSession, summary: dict, events: list[dict],
             say: Say) -> None:
    """The real-time set-up of this process (and a CPU hog, when asked for)."""
    config = plan.config
    notes = prepare_realtime(session.bench_cpu) if config.realtime_setup else []
    summary["realtime_setup"] = notes
    for note in notes:
        say(f"real time: {note}")
    if config.faults.cpu_hog:
        session.hog = start_cpu_hog(session.bench_cpu)
        events.append({"t": 0.0, "fault": "cpu hog started", "pid": session.hog.pid})


def _standstill(link: BusLink, readings: list[tuple[float, dict]], config: RunConfig,
                h: float) -> None:
    """The car at rest before tick 0, one frame per step of wall clock (the rate the ECU
    and the bus expect), each answered before the next (an ECU on its own clock answers no
    frame in particular: not waited for, but what it sent is read, so that tick 0 finds no
    backlog of old answers)."""
    due = time.perf_counter()
    for t, reading in readings:
        link.send(reading, t)
        if config.ecu_period_s is None:
            link.wait_for_answer(WAIT_SHARE_OF_WATCHDOG * config.watchdog_s)
        else:
            link.receive()
        due += h
        pause = due - time.perf_counter()
        if pause > 0:
            time.sleep(pause)


def _run_ticks(sched: RealtimeScheduler, task: Callable[[int], None], plan: RunPlan,
               state: dict, summary: dict, on_end: Callable[[], None],
               idle: Callable[[], None] | None = None) -> None:
    """The scheduler over ``task``, under Ctrl-C/SIGTERM handling; a stop by the user, the
    plant or the overrun policy goes to ``state["stop"]`` (who and why). ``on_end`` runs
    right after the last tick, with the real-time set-up still in force."""
    summary["phase"] = "run"
    with Interrupts() as interrupts:
        state["interrupts"] = interrupts
        interrupts.stop = lambda: setattr(sched, "stop_requested", True)
        try:
            sched.run(plan.n_ticks, task, idle=idle)
            if interrupts.count:
                state["stop"] = _user_stop(interrupts.signum)
        except KeyboardInterrupt as exc:
            state["stop"] = _user_stop(interrupts.signum or exc)
        except RealtimeAbort as exc:
            state["stop"] = {"by": "overrun policy", "reason": str(exc)}
        except FmuError as exc:  # Discard, terminate, NaN or an FMI error status mid-run
            state["stop"] = {"by": "plant", "reason": str(exc)}
        finally:
            on_end()


def _user_stop(how: int | BaseException | None) -> dict:
    """``state["stop"]`` of a run the user stopped (the signal, or its exception)."""
    return {"by": "user", "reason": f"interrupted ({stop_words(how)})"}


def _after_ticks(plan: RunPlan, session: RealtimeSession, link: BusLink, loop: PlantLoop,
                 sched: RealtimeScheduler, state: dict, say: Say) -> None:
    """The last heartbeat, then the machine's floor after the run (``--floor``, unless the
    user stopped it) while the real-time set-up is still in force."""
    state["cpu_times"].stop()
    _send_last_status(link, loop, sched, state)
    link.read_backlog()  # what a flood left in the socket goes into the trace and the counts
    if plan.config.floor_s > 0 and (state.get("stop") or {}).get("by") != "user":
        state["floor"]["after"] = _measure_floor(plan, session, "after", say)


def _measure_floor(plan: RunPlan, session: RealtimeSession, when: str,
                   say: Say) -> FloorPhase:
    """The machine's floor ``when`` ("before" or "after" the run): a bare loop on the
    bench's CPU here, with that CPU's steal meanwhile, and, for a spawned ECU, one on the
    ECU's CPU at its priority in a probe process at the same time (:mod:`hil.loop.floor`)."""
    config = plan.config
    say(f"machine floor {when} the run: a bare loop for {config.floor_s:g} s at "
        f"{config.rate_hz:g} Hz ...")
    probe = None
    if config.ecu == "spawn" and session.ecus.cpu is not None and config.realtime_setup:
        probe = FloorProbe(config.rate_hz, config.floor_s, config.overrun_strategy,
                           session.ecus.cpu, ECU_PRIORITY)
        probe.go()
    phase = floor_phase(config.rate_hz, config.floor_s, config.overrun_strategy,
                        session.bench_cpu)
    phase.probe = probe.figures() if probe is not None else None
    if probe is not None and phase.probe is None:
        say(f"warning: the floor on the ECU's CPU {probe.cpu} was not measured ({probe.error})")
    return phase


def _send_last_status(link: BusLink, loop: PlantLoop, sched: RealtimeScheduler,
                      state: dict) -> None:
    """The last heartbeat: ``done``, or ``error`` when the plant or the overrun policy ended
    the run; the ECU then stops supervising (no failsafe entry for a finished run)."""
    stop = state.get("stop") or {}
    try:
        heartbeat(link, loop, sched, "error" if stop.get("by") in ("plant", "overrun policy")
                  else "done")
    except Exception:  # the bus may be gone; the run is over anyway
        pass
