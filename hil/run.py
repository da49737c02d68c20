"""A bench run from start to finish: folder, baseline, dispatch to offline or real time,
metrics, summary, plots.

``execute(config)`` is the library entry point behind ``hil-run``; it returns the summary
that it also writes to ``summary.json``. Whatever happens (completion, Ctrl-C, an FMU that
stops or diverges, an ECU crash), the folder keeps what was recorded up to then.
"""

from __future__ import annotations

import datetime as _dt
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from can_protocol import load_database
from hil.baselines import BASELINES, COMPARE_PASSIVE_DAMPER, PASSIVE_DAMPER
from hil.check import require_plant
from hil.config import RunConfig
from hil.ecu_link.bus_choice import BusChoice, choose_bus, open_bus
from hil.ecu_link.command import ActuatorCommand
from hil.ecu_link.in_process import ConstantLink
from hil.ecu_link.offline_ecu import build_offline_core, offline_link
from hil.errors import ConfigError
from hil.kinds import CHOICES
from hil.loop.interrupts import deferred_interrupts, stop_words
from hil.loop.offline import run_plant_offline
from hil.loop.plan import RunPlan
from hil.loop.realtime import check_loop_bus_load, run_realtime
from hil.plant.factory import bench_start_values, default_fmu, plant_parameters
from hil.record.channels import load_channels
from hil.record.folder import check_folder, empty_folder
from hil.record.metrics import baseline_comparison, cut_channels, metrics_span, run_metrics
from hil.record.plots import plot_run
from hil.record.recovery import process_identity
from hil.record.spectra import spectra_summary
from hil.record.summary import set_phase, write_summary
from hil.record.verdict import Verdict, failed, stopped, verdict_of
from hil.road import Road, make_road
from hil.sensors import report_sensors, sensor_model

Say = Callable[[str], None]
#: Failsafe entries and exits an offline summary lists.
_EVENTS_SAID = 20


def prepare_folder(out: Path | None, road: str, controller: str,
                   overwrite: bool = False) -> Path:
    """Create the run folder (default: runs/<timestamp>_<road>_<controller>); with
    ``overwrite`` an existing folder's contents are removed first (a run refuses any other
    folder that is not empty before, :func:`check_folder`)."""
    if out is not None and overwrite and Path(out).is_dir():
        empty_folder(Path(out))
    if out is None:
        stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        out = Path("runs") / f"{stamp}_{road}_{controller}"
        n = 1
        while out.exists():
            n += 1
            out = Path("runs") / f"{stamp}_{road}_{controller}_{n}"
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise ConfigError(f"output folder '{out}' is not writable ({exc.strerror}); "
                          "choose another with --out") from exc
    return out


def make_run_road(config: RunConfig) -> Road:
    """The road of the run, with the speed given (else the road's own), the seed and the
    duration."""
    speed = {} if config.speed is None else {"speed": config.speed}
    return make_road(config.road, duration=config.duration, seed=config.seed, **speed,
                     **config.road_options)


def plan_run(config: RunConfig) -> RunPlan:
    """The checks before a run, in order: the options, the run folder (empty, or
    ``overwrite``), the CAN database, the road, the plant's checks
    (:data:`hil.check.PLANT_CHECKS`: the file, the mapping, the roles, its start), the bus
    (:func:`_bus_checks`); the plan of the run (no folder made yet). Raises ConfigError
    (one line) at the first problem."""
    config.validate(CHOICES)
    check_folder(config.out, config.overwrite)
    if config.dbc is not None:  # both modes' frames go through it
        load_database(config.dbc)
    road = make_run_road(config)
    duration = config.duration if config.duration is not None else road.default_duration
    n_ticks = int(round(duration * config.rate_hz))
    if n_ticks < 1:
        raise ConfigError(f"--duration {duration:g} s is shorter than one step at "
                          f"{config.rate_hz:g} Hz")
    fmu = Path(config.fmu) if config.fmu else default_fmu(config.fmi_version)
    start_values = bench_start_values(config.damper, config.set_values)
    # the plant's checks, in the order and with the words of hil-run check
    notes = require_plant(fmu, config.mapping, config.controller, config.sensors,
                          config.damper, start_values, config.rate_hz).warnings
    bus = None if config.offline else _bus_checks(config)
    fmu_params = plant_parameters(fmu, config.set_values)
    core = build_offline_core(config, fmu_params)  # the law, its options, the MR coefficients
    _check_failsafe_current(config.failsafe_current, core.params.i_max)
    sensors = sensor_model(config.sensor_model)
    sensors.check(config.rate_hz)
    return RunPlan(config, fmu, road, 1.0 / config.rate_hz, n_ticks, Path("."), start_values,
                   fmu_params, bus, tuple(notes), sensors)


def _check_failsafe_current(current: float, i_max: float) -> None:
    """ConfigError unless the failsafe coil current [A] is one the damper (and so the ECU and
    the CurrentCommand frame) can take: 0 .. i_max."""
    if not 0.0 <= current <= i_max:
        raise ConfigError(f"--failsafe-current {current:g} A is outside the damper's 0 .. "
                          f"{i_max:g} A (its i_max; --set i_max=A changes it)")


def _bus_checks(config: RunConfig) -> BusChoice:
    """What a real-time run's bus needs before any work: the frames' load within the bit
    rate, the bus chosen and opened once (its interface and library)."""
    choice = choose_bus(config.bus_options(), private_group=config.ecu == "spawn",
                        needs_fd=config.secoc_key is not None)
    check_loop_bus_load(config, choice.options, lambda _line: None)
    open_bus(choice).shutdown()
    return choice


def _first_summary(plan: RunPlan) -> dict:
    config = plan.config
    return {
        "mode": "offline" if config.offline else "realtime",
        "status": "running",
        "phase": "baseline" if config.compare == COMPARE_PASSIVE_DAMPER else "start-up",
        "started": _dt.datetime.now().isoformat(timespec="seconds"),
        "process": process_identity(),  # who writes this folder: hil-run recover asks
        "config": config.by_section(),
        "fmu": str(plan.fmu),
        "road": plan.road.describe(),
        "step_s": plan.h,
        "duration_s": plan.duration,
    }


def run_baseline(plan: RunPlan) -> dict:
    """The passive damper on the same road, offline, in ``folder/baseline``; its channels."""
    base = replace(plan, folder=plan.folder / "baseline", sensor_model=None,
                   config=replace(plan.config, controller="passive"),
                   start_values=bench_start_values("passive", plan.config.set_values))
    return run_plant_offline(base, lambda plant: ConstantLink(ActuatorCommand(0.0,
                                                                              plan.c_passive)))


def run_offline(plan: RunPlan, summary: dict, say: Say) -> dict:
    """The offline mode: the ECU's code in this process; fills ``summary``; the channels."""
    config = plan.config
    core = build_offline_core(config, plan.fmu_params)
    summary["ecu"] = {"parameters": core.parameters()}
    say(f"offline: {config.controller} on {config.damper} damper, {plan.n_ticks} steps of "
        f"{plan.h * 1e3:g} ms")
    set_phase(plan.folder, summary, "run")
    link = offline_link(config, core, plan.h)
    t_wall = time.perf_counter()
    data = run_plant_offline(plan, lambda plant: link, core.needs)
    wall = time.perf_counter() - t_wall
    summary["offline"] = {"wall_s": round(wall, 3),
                          "steps_per_s": round(plan.n_ticks / wall, 1) if wall > 0 else None,
                          "loop": data["_loop"]}
    if link.scaling is not None:  # the frames' DBC scaling saturates as on the bus
        summary["can"] = {"saturated": dict(link.scaling.codec.saturated)}
    counts = link.watchdog.counts
    if counts.watchdog_trips:  # the bench's watchdog, as in real time
        summary.setdefault("can", {}).update(
            watchdog_trips=counts.watchdog_trips, failsafe_ticks=counts.failsafe_ticks,
            failsafe_events=counts.failsafe_events[:_EVENTS_SAID])
    refused = link.refusals.to_json()
    if refused:
        summary["ecu_refused"] = refused
    report_sensors(summary, data.get("_sensors"), say)
    if data["_stop"]:
        summary["stop"] = data["_stop"]
    if data["_notes"]:
        summary["plant_notes"] = data["_notes"]
        for note in data["_notes"]:
            say(f"note: {note}")
    return data


def channels_of(data: dict) -> dict:
    """The recorded channel arrays of a driver's result (without its ``_`` entries)."""
    return {n: v for n, v in data.items() if not n.startswith("_")}


def _baseline_part(plan: RunPlan, base: dict) -> dict:
    """The baseline's own verdict and how far it recorded (its metrics come with the run's,
    over the span both cover: :func:`hil.record.metrics.baseline_comparison`)."""
    channels = channels_of(base)
    part = {"name": PASSIVE_DAMPER, "what": BASELINES[PASSIVE_DAMPER], "controller": "passive",
            "damper": "passive", "c_passive": plan.c_passive,
            "recorded": metrics_span(channels, plan.duration)}
    stop = base["_stop"]
    verdict = stopped(stop["by"], stop["reason"], stop["at_s"]) if stop else Verdict("completed")
    part["verdict"] = verdict.to_json()
    return part


def _write_up(plan: RunPlan, summary: dict, data: dict, baseline: dict | None,
              base_data: dict | None, c_range: tuple[float, float]) -> None:
    """Metrics (marked partial when the run ended early), the comparison with the baseline
    over the span both cover, the verdict."""
    set_phase(plan.folder, summary, "write-up")
    channels = channels_of(data)
    summary["metrics"] = run_metrics(channels, *c_range)
    summary["metrics_span"] = metrics_span(channels, plan.duration)
    summary["ticks_recorded"] = int(channels["t"].size)
    base_channels = None
    if baseline is not None:
        summary["baseline"] = baseline
        base_channels = channels_of(base_data)
        baseline.update(baseline_comparison(channels, base_channels, c_range,
                                            summary["metrics"], plan.duration))
        if "span" in baseline:  # the PSDs of the same span too
            base_channels = cut_channels(base_channels, baseline["span"]["to_s"])
    if plan.road.random_road and channels["t"].size:
        summary["psd"] = spectra_summary(plan.folder, channels, base_channels,
                                         plan.fmu_params)
        if "warning" in summary["psd"]:
            summary.setdefault("warnings", []).append(summary["psd"]["warning"])
    verdict = verdict_of(summary, plan.config.overrun_limit_per_10k)
    summary["status"] = verdict.status
    summary["verdict"] = verdict.to_json()


def _plots(plan: RunPlan, summary: dict, data: dict, with_baseline: bool) -> None:
    channels = channels_of(data)
    if plan.config.plots and channels["t"].size:
        base_channels = load_channels(plan.folder / "baseline") if with_baseline else None
        plot_run(plan.folder, channels, base_channels, summary)


def _finish(plan: RunPlan, summary: dict, verdict: Verdict | None = None) -> None:
    if verdict is not None:
        summary["status"] = verdict.status
        summary["verdict"] = verdict.to_json()
    if summary["status"] in ("stopped", "failed"):
        summary["stop_reason"] = summary["verdict"]["reasons"][0]
    if summary["status"] != "failed":
        summary.pop("phase", None)
    summary["finished"] = _dt.datetime.now().isoformat(timespec="seconds")
    write_summary(plan.folder, summary)


def execute(config: RunConfig, say: Say = print) -> dict:
    """Run the bench as configured; return (and write) the summary, whose ``status`` is the
    verdict (:mod:`hil.record.verdict`). An error after the run folder exists is written
    as a ``failed`` verdict with its phase, then raised. Ctrl-C or SIGTERM at any moment
    after that is written as a ``stopped`` verdict (by the user, with the phase and, once
    ticks ran, the simulated time), then raised as KeyboardInterrupt: what was recorded up
    to then stays in the folder."""
    try:
        plan = plan_run(config)
    except KeyboardInterrupt as exc:
        exc.add_note("before the run folder was made: nothing was run")
        raise
    with deferred_interrupts():  # a folder is never left without its summary
        plan = replace(plan, folder=prepare_folder(config.out, config.road, config.controller,
                                                   config.overwrite))
        summary = _first_summary(plan)
        if plan.notes:
            summary["warnings"] = list(plan.notes)
        write_summary(plan.folder, summary)
    say(f"run folder: {plan.folder}")
    for note in plan.notes:
        say(f"warning: {note}")
    try:
        late = _run_phases(plan, summary, say)
    except KeyboardInterrupt as exc:
        with deferred_interrupts(reraise=False):
            verdict = user_stop(summary, exc)
            _finish(plan, summary, verdict)
        exc.add_note(f"{verdict.line()}; written to {plan.folder / 'summary.json'}")
        raise
    except BaseException as exc:
        phase = summary.get("phase", "run")
        with deferred_interrupts(reraise=False):
            _finish(plan, summary, failed(phase, str(exc) or type(exc).__name__))
        exc.add_note(f"phase {phase}; written to {plan.folder / 'summary.json'}")
        raise
    if late is not None:
        late.add_note(f"as the verdict was written; the run {summary['status']}")
        raise late
    return summary


def _run_phases(plan: RunPlan, summary: dict, say: Say) -> KeyboardInterrupt | None:
    """The baseline, the run, the write-up and the figures; the verdict written. A Ctrl-C
    that came while it was written is returned (the verdict stands)."""
    config = plan.config
    c_range = (plan.fmu_params.get("c_min", 1200.0), plan.fmu_params.get("c_max", 3500.0))
    baseline = base_data = None
    if config.compare == COMPARE_PASSIVE_DAMPER:
        say(f"baseline: {BASELINES[PASSIVE_DAMPER]}")
        base_data = run_baseline(plan)
        if base_data.get("_interrupt") is not None:  # Ctrl-C in the baseline
            raise base_data["_interrupt"]
        baseline = _baseline_part(plan, base_data)
    data = (run_offline(plan, summary, say) if config.offline
            else run_realtime(plan, summary, say))
    with deferred_interrupts():  # the metrics and the verdict of what ran, whole
        _write_up(plan, summary, data, baseline, base_data, c_range)
    _plots(plan, summary, data, baseline is not None)
    with deferred_interrupts(reraise=False) as held:
        _finish(plan, summary)
    return held.first


def user_stop(summary: dict, exc: BaseException | None = None) -> Verdict:
    """The verdict of a run the user stopped (Ctrl-C or SIGTERM) in its current phase; the
    simulated time when ticks were recorded."""
    stop = summary.get("stop") or {}
    if stop.get("by") == "user":  # the loop stopped after a tick and said when
        return stopped("user", stop["reason"], stop.get("at_s"))
    phase = summary.get("phase", "start-up")
    reason = f"interrupted ({stop_words(exc)}) in phase {phase}"
    if phase != "write-up" or "verdict" not in summary:
        return stopped("user", reason, None)
    own = Verdict(**summary["verdict"])  # the run's own verdict, kept beside the stop
    verdict = stopped("user", reason + ": the run had ended, its records and metrics are "
                      "complete; the figures were not drawn", own.at_s)
    verdict.reasons += own.reasons
    return verdict
