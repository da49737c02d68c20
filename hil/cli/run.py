"""The main run of ``hil-run`` (no subcommand): its options, the RunConfig they make, the
printed Table 3 row (the run itself is :mod:`hil.cli.bench`, loaded only when it starts)."""

from __future__ import annotations

import argparse
from pathlib import Path

from can_protocol.bus_options import CanBusOptions, add_bus_options
from can_protocol.secoc import add_readable_key_option
from hil.baselines import (
    BASELINES,
    COMPARE_CHOICES,
    COMPARE_PASSIVE_DAMPER,
    LABELS,
    PASSIVE_DAMPER,
    controller_label,
)
from hil.config import (
    DEFAULT_CATCH_UP_LAG,
    DEFAULT_OVERRUN_LIMIT_PER_10K,
    OFFLINE_ONLY,
    REALTIME_ONLY,
    FaultPlan,
    RunConfig,
    flat_config,
)
from hil.kinds import CHOICES
from hil.loop.floor import FLOOR_PHASES
from hil.record.verdict import (
    Verdict,
    ecu_hold_ups,
    ecu_pauses,
    ecu_summaries,
    silences_text,
    steal_text,
)


def _set_value(text: str) -> tuple[str, float | int | str]:
    name, sep, value = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"--set takes name=value, got '{text}'")
    for cast in (int, float):
        try:
            return name, cast(value)
        except ValueError:
            pass
    return name, value


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of a run, in groups: road, controller and plant, real time, bus, faults,
    output."""
    _add_road(p)
    _add_plant(p)
    _add_realtime(p)
    _add_bus(p)
    _add_faults(p)
    _add_output(p)
    _say_where(p)


def _say_where(p: argparse.ArgumentParser) -> None:
    """Begin the help of each option that applies to one mode only with that mode (the
    config's tables, which refuse it in the other)."""
    for action in p._actions:
        flags = set(action.option_strings)
        for mode, table in (("real time", REALTIME_ONLY), ("offline", OFFLINE_ONLY)):
            if flags & set(table.values()) and action.help and not action.help.startswith(
                    mode):
                action.help = f"{mode} only: {action.help}"


#: The road options of the command line: dest -> the name :func:`hil.road.make_road` takes.
ROAD_ARGS = {"road_class": "road_class", "road_file": "csv_path", "height": "height",
             "length": "length", "freq": "freq", "amplitude": "amplitude", "noise": "noise"}


def _add_road(p: argparse.ArgumentParser) -> None:
    road = p.add_argument_group(
        "road", "Each option applies to the roads named first in its help; given for another "
                "road it is refused.")
    road.add_argument("--road", default="bump",
                      help=f"{', '.join(CHOICES.roads)} (default: bump)")
    road.add_argument("--road-class", help="iso8608: ISO 8608 class A..H (default C)")
    road.add_argument("--road-file", type=Path, help="csv: CSV of t or x vs height")
    road.add_argument("--speed", type=float,
                      help="bump, iso8608, csv by distance: vehicle speed [m/s] (default 10)")
    road.add_argument("--duration", type=float,
                      help="every road: run duration [s] (default per road)")
    road.add_argument("--seed", type=int, default=0,
                      help="every road: the seed of the random road, iso8608 (the others are "
                           "deterministic; a sweep may cross roads and seeds) (default 0)")
    road.add_argument("--height", type=float, help="bump: height [m] (default 0.10)")
    road.add_argument("--length", type=float, help="bump: length [m] (default 5)")
    road.add_argument("--freq", type=float, help="sine: frequency [Hz] (default 1.5)")
    road.add_argument("--amplitude", type=float,
                      help="sine, sweep: amplitude [m] (default 0.01, 0.005)")
    road.add_argument("--noise", choices=("iso", "literal"),
                      help="iso8608: white-noise scaling of eq. 3.11 (default iso)")


def _add_plant(p: argparse.ArgumentParser) -> None:
    ctl = p.add_argument_group("controller and plant")
    ctl.add_argument("--controller", default="mixed", help="control law (default mixed)")
    ctl.add_argument("--damper", default="mr", choices=CHOICES.dampers,
                     help="damper of the plant (default mr)")
    ctl.add_argument("--sensors", default="estimated", choices=CHOICES.sensor_modes,
                     help="what the ECU sees (default estimated)")
    ctl.add_argument("--sensor-model", default="perfect", metavar="PRESET|FILE",
                     help="the car's sensors between plant and frame: perfect (default), "
                          "typical, worst or a TOML file (docs/sensors.md)")
    ctl.add_argument("--ecu-delay-ms", type=float, default=0.0,
                     help="ECU compute delay: each command leaves this long after its "
                          "computation starts [ms] (default 0)")
    ctl.add_argument("--ecu-period-ms", type=float,
                     help="the ECU runs its own task at this period on the newest sample "
                          "[ms] (default: it answers each Sensors frame)")
    ctl.add_argument("--fmu", type=Path, help="plant FMU (default: the embedded quarter car)")
    ctl.add_argument("--map", dest="mapping", type=Path,
                     help="TOML file binding the bench's roles to the FMU's variables")
    ctl.add_argument("--check", action="store_true",
                     help="validate the FMU and mapping, print its variables, do not run")
    ctl.add_argument("--coefficients", type=Path,
                     help="MR inverse-model coefficient file for the ECU (default: shipped)")
    ctl.add_argument("--fmi", type=int, default=2, choices=(2, 3),
                     help="FMI version of the embedded FMU")
    ctl.add_argument("--law-option", dest="law_options", action="append", type=_set_value,
                     default=[], metavar="NAME=VALUE",
                     help="an option of the control law, repeatable (e.g. alpha=12 for "
                          "sh-add [rad/s]; a name the law does not take is refused, naming "
                          "those it takes)")
    ctl.add_argument("--set", dest="set_values", action="append", type=_set_value,
                     default=[], metavar="NAME=VALUE", help="FMU start value (repeatable)")


def _add_realtime(p: argparse.ArgumentParser) -> None:
    rt = p.add_argument_group("real time")
    rt.add_argument("--rate", type=float, default=1000.0, help="loop rate [Hz] (default 1000)")
    rt.add_argument("--offline", action="store_true",
                    help="simulation: same FMU and ECU code in one process, no bus")
    rt.add_argument("--standstill", type=float, default=1.0, metavar="S",
                    help="the car at rest this long before the road starts, the ECU's sensor "
                         "calibration [s] (default 1)")
    rt.add_argument("--no-frame-scaling", action="store_true",
                    help="offline: plain floats to the ECU instead of the DBC's scaling")
    rt.add_argument("--offline-loop", default="auto", choices=CHOICES.offline_loops,
                    help="offline: compiled ticks where they give the Python loop's rows bit "
                         "for bit (auto, default), or the Python loop (the reference)")
    rt.add_argument("--ecu", default="spawn", choices=CHOICES.ecu_modes,
                    help="spawn the ECU process (default) or wait for one on the bus")
    rt.add_argument("--ecu-start-timeout", type=float, default=30.0,
                    help="how long to wait for the spawned ECU to come up [s] (default 30)")
    rt.add_argument("--catch-up", default="wait", choices=CHOICES.catch_up_modes,
                    help="a late tick waits (up to half the watchdog time) while the ECU is more "
                         "than --catch-up-lag frames behind (wait, default), or runs at once "
                         "(race); lockstep: every tick waits for the answer to the previous "
                         "frame (deterministic, as offline)")
    rt.add_argument("--catch-up-lag", type=int, default=DEFAULT_CATCH_UP_LAG, metavar="FRAMES",
                    help="with --catch-up wait: Sensors frames the ECU may be behind a late "
                         f"tick before it waits (default {DEFAULT_CATCH_UP_LAG}; 0: the answer "
                         "to the previous frame)")
    rt.add_argument("--overrun-limit", type=float, default=DEFAULT_OVERRUN_LIMIT_PER_10K,
                    metavar="PER_10K", help="more overruns per 10,000 ticks than this make the "
                    f"run degraded (default {DEFAULT_OVERRUN_LIMIT_PER_10K:g})")
    rt.add_argument("--ecu-receive-spin-us", type=float, metavar="US",
                    help="the spawned ECU polls the bus this long before and after each "
                         "Sensors frame is due instead of blocking [us] (default: 15 %% of "
                         "the period, at most 100, when it runs real-time; 0: it blocks, and "
                         "each frame must wake it)")
    rt.add_argument("--floor", type=float, default=0.0, metavar="SECONDS",
                    help="measure the machine's floor before and after the run: a bare loop "
                         "this long each time at the same rate, CPU and priority (and one on "
                         "a spawned ECU's CPU at its priority), reported beside the run's "
                         "overruns")
    rt.add_argument("--accept-degraded", action="store_true",
                    help="exit 0 for a degraded run (the verdict still says degraded)")
    rt.add_argument("--overrun-strategy", default="queue", choices=CHOICES.overrun_strategies,
                    help="after a stall longer than a period: run the late ticks back to back "
                         "until on schedule (queue, default: simulated time keeps to wall "
                         "clock) or drop the sampling instants that passed (skip: each one an "
                         "overrun, simulated time falls behind by them)")
    rt.add_argument("--max-overruns", type=int,
                    help="abort after this many overruns (default: continue and report)")
    rt.add_argument("--watchdog-ms", type=float, default=20.0,
                    help="failsafe when no valid command for this long [ms]")
    rt.add_argument("--failsafe-current", type=float, default=1.0, help="failsafe current [A]")
    rt.add_argument("--no-rt-setup", action="store_true",
                    help="skip SCHED_FIFO, mlockall and CPU pinning")


def _add_bus(p: argparse.ArgumentParser) -> None:
    # python-can's own bus options (-i/--interface, -c/--channel, -b/--bitrate, --fd, ...);
    # left out: python-can's config file and CAN_* environment, else vcan0 or UDP multicast
    add_bus_options(p, "CAN bus (python-can's options, for the bench, the ECU and the bus "
                       "monitor alike; left out: python-can's config file and CAN_* "
                       "environment, else vcan0 if it exists, else UDP multicast on this "
                       "machine; --fd: every frame CAN FD, see docs/can.md)")
    bus = p.add_argument_group("CAN database")
    bus.add_argument("--dbc", type=Path,
                     help="CAN database for both sides (default: the shipped one)")
    bus.add_argument("--force-bus-load", action="store_true",
                     help="run even when the bus would be loaded beyond 100 %%")
    bus.add_argument("--secoc", dest="secoc_key", type=Path, metavar="KEYFILE",
                     help="authenticated frames (AUTOSAR SecOC, AES-128 CMAC, CAN FD) on both "
                          "sides, key file: 32 hex digits on one line, readable by its owner "
                          "only (see docs/can.md)")
    add_readable_key_option(bus)


def _add_faults(p: argparse.ArgumentParser) -> None:
    flt = p.add_argument_group("fault injection (real time; see docs/faults.md)")
    flt.add_argument("--drop", type=float, default=0.0, help="share of frames dropped")
    flt.add_argument("--corrupt", type=float, default=0.0,
                     help="share of frames with one bit flipped")
    flt.add_argument("--duplicate", type=float, default=0.0, help="share of frames sent twice")
    flt.add_argument("--delay", type=float, default=0.0, help="share of frames delayed")
    flt.add_argument("--delay-ms", type=float, default=5.0, help="delay of those frames [ms]")
    flt.add_argument("--fault-direction", default="both", choices=CHOICES.fault_directions,
                     help="which frames the faults hit (default both)")
    flt.add_argument("--fault-seed", type=int, default=1, help="seed of the frame faults")
    flt.add_argument("--kill-ecu-at", type=float, help="kill the ECU process at this time [s]")
    flt.add_argument("--restart-ecu-after", type=float,
                     help="restart it this long after the kill [s]")
    flt.add_argument("--freeze-sensors-at", type=float,
                     help="from this time [s] send the same sensor values")
    flt.add_argument("--freeze-for", type=float, help="for this long [s] (default: to the end)")
    flt.add_argument("--cpu-hog", action="store_true",
                     help="a busy process on the bench's CPU during the run")


def _add_output(p: argparse.ArgumentParser) -> None:
    out = p.add_argument_group("output")
    out.add_argument("--out", type=Path,
                     help="run folder (default runs/<time>_<road>_<ctl>); one that is not "
                          "empty is refused unless --overwrite")
    out.add_argument("--overwrite", action="store_true",
                     help="with --out: remove the folder's old contents before the run")
    out.add_argument("--compare", default=COMPARE_PASSIVE_DAMPER, choices=COMPARE_CHOICES,
                     help="the baseline run to compare with: passive-damper (default), the "
                          "passive damper at its passive coefficient offline on the same "
                          "road, or none (the passive law on the MR damper is --controller "
                          "passive)")
    out.add_argument("--trace-format", choices=CHOICES.trace_formats,
                     help="also write the CAN trace as trace.asc, trace.blf or trace.mf4 "
                          "(ASAM MDF4 bus logging)")
    out.add_argument("--csv", action="store_true",
                     help="also write channels.csv (the full-rate copy is channels.mf4)")
    out.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    out.add_argument("--log-channel", dest="trace_channel", metavar="NAME",
                     help="channel name written in the CAN trace (default: the SocketCAN "
                          "channel; vcan0 for UDP multicast)")
    out.add_argument("--full-trace", action="store_true",
                     help="also log every frame on the bus (candump_full.log, written by the "
                          "bus monitor, not in the tick)")
    out.add_argument("--no-bus-monitor", action="store_true",
                     help="do not count the bus's frames in a separate listener process")
    out.add_argument("--quiet", "-q", action="store_true", help="no progress line")


def config_from_args(args: argparse.Namespace) -> RunConfig:
    """Turn parsed options into a RunConfig."""
    road_options = {name: getattr(args, dest) for dest, name in ROAD_ARGS.items()
                    if getattr(args, dest) is not None}
    return RunConfig(
        road=args.road, road_options=road_options, speed=args.speed, duration=args.duration,
        seed=args.seed, controller=args.controller, damper=args.damper, sensors=args.sensors,
        rate_hz=args.rate, offline=args.offline, fmu=args.fmu, mapping=args.mapping,
        fmi_version=args.fmi,
        set_values=dict(args.set_values), law_options=dict(args.law_options), out=args.out,
        overwrite=args.overwrite,
        overrun_limit_per_10k=args.overrun_limit, accept_degraded=args.accept_degraded,
        floor_s=args.floor,
        **RunConfig.bus_fields(CanBusOptions.from_namespace(args)),
        force_bus_load=args.force_bus_load,
        ecu=args.ecu, compare=None if args.compare == "none" else args.compare,
        max_overruns=args.max_overruns, overrun_strategy=args.overrun_strategy,
        watchdog_s=args.watchdog_ms / 1e3,
        failsafe_current=args.failsafe_current, trace_format=args.trace_format,
        channels_csv=args.csv,
        realtime_setup=not args.no_rt_setup, plots=not args.no_plots, quiet=args.quiet,
        coefficients=args.coefficients, dbc=args.dbc,
        ecu_start_timeout_s=args.ecu_start_timeout, catch_up=args.catch_up,
        catch_up_lag=args.catch_up_lag,
        faults=fault_plan_from_args(args), sensor_model=args.sensor_model,
        frame_scaling=not args.no_frame_scaling, offline_loop=args.offline_loop,
        ecu_compute_delay_s=args.ecu_delay_ms / 1e3,
        standstill_s=args.standstill,
        ecu_period_s=None if args.ecu_period_ms is None else args.ecu_period_ms / 1e3,
        ecu_receive_spin_s=(None if args.ecu_receive_spin_us is None
                            else args.ecu_receive_spin_us * 1e-6),
        secoc_key=args.secoc_key, secoc_readable_key_ok=args.secoc_readable_key_ok,
        trace_channel=args.trace_channel,
        full_trace=args.full_trace, bus_monitor=not args.no_bus_monitor)


def fault_plan_from_args(args: argparse.Namespace) -> FaultPlan:
    """The fault-injection options as a FaultPlan."""
    return FaultPlan(drop=args.drop, corrupt=args.corrupt, duplicate=args.duplicate,
                         delay=args.delay, delay_s=args.delay_ms / 1e3,
                         direction=args.fault_direction, kill_ecu_at=args.kill_ecu_at,
                         restart_ecu_after=args.restart_ecu_after,
                         freeze_sensors_at=args.freeze_sensors_at, freeze_for=args.freeze_for,
                         cpu_hog=args.cpu_hog, seed=args.fault_seed)


METRIC_ROWS = (("RMS body acceleration [m/s2]", "body_acc_rms", "{:.4f}"),
               ("  ISO 2631 W_k-weighted [m/s2]", "body_acc_wk_rms", "{:.4f}"),
               ("  VDV, W_k [m/s1.75]", "body_acc_vdv", "{:.4f}"),
               ("  MTVV (1 s), W_k [m/s2]", "body_acc_mtvv", "{:.4f}"),
               ("  crest factor, W_k [1]", "body_acc_crest", "{:.2f}"),
               ("peak body acceleration [m/s2]", "body_acc_peak", "{:.4f}"),
               ("RMS tire dynamic load [N]", "tire_load_rms", "{:.1f}"),
               ("RMS suspension working space [m]", "sws_rms", "{:.5f}"))


def _print_metrics(summary: dict) -> None:
    """The paper's Table 3 row: the passive damper, this controller and the change, every
    column over the same span (the one both records cover), and which span when it is not
    the plan."""
    part = summary.get("baseline") or {}
    base = part.get("metrics")
    m = part.get("run_metrics") or summary.get("metrics") or {}
    change = part.get("change_percent") or {}
    run = controller_label(flat_config(summary["config"])["controller"])
    print()
    print(f"{'':34s}{LABELS[PASSIVE_DAMPER]:>16s}{run:>16s}{'change':>10s}")
    for label, key, fmt in METRIC_ROWS:
        b = fmt.format(base[key]) if base and base.get(key) is not None else "-"
        v = fmt.format(m[key]) if m.get(key) is not None else "-"
        c = f"{change[key]:+.2f} %" if change.get(key) is not None else "-"
        print(f"{label:34s}{b:>16s}{v:>16s}{c:>10s}")
    if m.get("flutter_per_s") is not None:
        print(f"{'control flutter [1/s]':34s}{'':>16s}{m['flutter_per_s']:>16.2f}")
    if base and part.get("c_passive") is not None:
        print(f"{LABELS[PASSIVE_DAMPER]}: {BASELINES[PASSIVE_DAMPER]}; c_passive = "
              f"{part['c_passive']:g} N.s/m")
    line = span_line(summary)
    if line:
        print(line)
    base_verdict = part.get("verdict") or {}
    if base_verdict.get("status", "completed") != "completed":
        print(f"baseline {Verdict(**base_verdict).line()}")


def span_line(summary: dict) -> str | None:
    """Which span the row covers, when it is not the whole plan: ``partial: every column
    covers 0.001 to 0.480 s of the 5 s planned (...)``; None for a whole run."""
    part = summary.get("baseline") or {}
    own = summary.get("metrics_span") or {}
    span = part.get("span") if part.get("metrics") else own
    if not span or not (span.get("partial") or span.get("cut")):
        return None
    if not summary.get("ticks_recorded", 1):
        return f"partial: no tick was recorded of the {span['planned_s']:g} s planned"
    what = "every column covers" if part.get("metrics") else "the metrics cover"
    text = (f"partial: {what} t = {span['from_s']:g} to {span['to_s']:.3f} s of the "
            f"{span['planned_s']:g} s planned")
    if part.get("run_metrics"):
        text += " (the passive baseline ended early: the run's metrics are cut to its span)"
    elif span.get("cut"):
        text += " (the run ended early: the passive baseline is cut to the same span)"
    return text


PSD_ROWS = (("body acc. [m/s2]", "body_acc", "{:.4f}"), ("tire load [N]", "tire_load", "{:.1f}"),
            ("working space [m]", "susp_defl", "{:.5f}"))


def _print_spectra(summary: dict) -> None:
    """A random road's band RMS from the PSDs: the passive damper, this controller and the
    change."""
    psd = summary.get("psd") or {}
    bands = psd.get("bands")
    if not bands:
        return
    print(f"\nPSD band RMS ({psd['method']}; the spectra in {psd['file']})")
    if psd.get("warning"):
        print(f"warning: {psd['warning']}")
    run_label = controller_label(flat_config(summary["config"])["controller"])
    print(f"  {'':32s}{LABELS[PASSIVE_DAMPER]:>16s}{run_label:>16s}{'change':>10s}")
    for band, b in bands.items():
        print(f"  {band.replace('_', ' ')} band {b['from_hz']:.2f}-{b['to_hz']:.2f} Hz")
        for label, key, fmt in PSD_ROWS:
            e = (psd["band_rms"].get(key) or {}).get(band) or {}
            base = (fmt.format(e[PASSIVE_DAMPER]) if e.get(PASSIVE_DAMPER) is not None
                    else "-")
            run = fmt.format(e["run"]) if e.get("run") is not None else "-"
            change = (f"{e['change_percent']:+.2f} %" if e.get("change_percent") is not None
                      else "-")
            print(f"    {label:30s}{base:>16s}{run:>16s}{change:>10s}")


def _print_timing(summary: dict) -> None:
    rt = summary.get("realtime")
    if rt:
        lat = rt["lateness_us"]
        can_part = summary.get("can", {})
        ta = can_part.get("turnaround_us") or {}
        print(f"\nreal time: {rt['ticks']} ticks at {rt['rate_hz']:g} Hz, overruns "
              f"{rt['overruns']}, lateness p50/p99/p99.9/max {lat['p50']}/{lat['p99']}/"
              f"{lat['p999']}/{lat['max']} us; ECU turnaround p50 {ta.get('p50')} us; "
              f"frames sent {can_part.get('frames_sent')}, received "
              f"{can_part.get('frames_received')}; {can_part.get('bus_load_percent')} % bus load")
        if rt.get("skipped_instants"):
            print(f"overrun strategy skip: {rt['skipped_instants']} sampling instants dropped, "
                  f"simulated time {rt['behind_wall_clock_s']:g} s behind wall clock (the "
                  f"longest gap {1e3 * rt['longest_skip_s']:.1f} ms)")
        _print_ecu_failsafe(summary)
        if rt.get("floor"):
            _print_floor(rt["floor"], rt)
    elif summary.get("offline"):
        off = summary["offline"]
        loop = off.get("loop", "python")
        ticks = "compiled ticks" if loop == "compiled" else "Python ticks" + loop[len("python"):]
        print(f"\noffline: {off['steps_per_s']} steps/s, {ticks}")


def _print_ecu_failsafe(summary: dict) -> None:
    """The ECU's failsafe entries of a real-time run, and the bench's silences that explain
    them (the bench applies none of the ECU's failsafe commands: its own watchdog decides)."""
    ecus = ecu_summaries(summary.get("ecu"))
    entries = sum(int(e.get("failsafe_entries") or 0) for e in ecus)
    held_up = sum(int(e.get("failsafe_entries_held_up") or 0) for e in ecus)
    hold_ups, worst = ecu_hold_ups(ecus)
    paused, longest = ecu_pauses(ecus)
    silences = (summary.get("realtime") or {}).get("silences") or {}
    if not entries and not hold_ups and not paused and not silences.get("count"):
        return
    text = f"ECU failsafe entries: {entries}"
    text += f" (the ECU held up itself: {held_up})" if entries else ""
    if hold_ups:
        text += (f"; the ECU held up {hold_ups} time(s), a sensor frame up to {worst:g} ms "
                 "in its socket (not answered; its watchdog counts from the arrival)")
    if paused:
        text += (f"; the ECU not run {paused} time(s), up to {longest:g} ms (not counted by "
                 "its watchdog)")
    if silences.get("count"):
        text += f"; {silences_text(silences)}"
        steal = steal_text((summary.get("realtime") or {}).get("platform_s"))
        text += f"; {steal}" if steal else ""
    print(text)


def _floor_phases_text(part: dict) -> str:
    """Overruns per 10,000 ticks of each floor phase, e.g. ``before 5.3, after 24.5``."""
    return ", ".join(f"{when} {part[when]['overruns_per_10k']:g}" for when in FLOOR_PHASES
                     if when in part)


def _steal_beside(floor_steal: float | None, floor_s: float, run_steal: float | None,
                  run_s: float) -> str:
    """``; steal 0.4 s of its 60 s (the run's: 2.3 s of 60 s)``, or "" when not known."""
    if floor_steal is None or run_steal is None:
        return ""
    return (f"; steal {floor_steal:g} s of its {floor_s:g} s (the run's: {run_steal:g} s of "
            f"{run_s:g} s)")


def _print_floor(floor: dict, rt: dict) -> None:
    """The machine's floor beside the run's figures: the bench's CPU, the ECU's if probed,
    each with what the hypervisor took from that CPU (steal) in the floor and in the run."""
    platform = rt.get("platform_s") or {}
    run_s = (rt["ticks"] + (rt.get("skipped_instants") or 0)) / rt["rate_hz"]  # wall clock
    print(f"machine floor, bare loops of {floor['seconds']:g} s in all on the bench's CPU at "
          f"its priority: overruns {floor['overruns_per_10k']:g} per 10,000 ticks "
          f"({_floor_phases_text(floor)}; the run: {rt['overruns_per_10k']:g}), lateness p99 "
          f"{floor['lateness_us']['p99']} us (the run: {rt['lateness_us']['p99']} us)"
          + _steal_beside(floor.get("steal_s"), floor["seconds"],
                          (platform.get("bench") or {}).get("steal"), run_s))
    ecu = floor.get("ecu_cpu")
    if ecu:
        print(f"machine floor on the ECU's CPU {ecu['cpu']} (SCHED_FIFO {ecu['priority']}): "
              f"overruns {ecu['overruns_per_10k']:g} per 10,000 ticks "
              f"({_floor_phases_text(ecu)})"
              + _steal_beside(ecu.get("steal_s"), floor["seconds"],
                              (platform.get("ecu") or {}).get("steal"), run_s))


def _print_faults(summary: dict) -> None:
    """What was injected and what it did, as counted on both sides."""
    faults = summary.get("faults")
    if not faults:
        return
    for direction, counts in (faults.get("injected_frames") or {}).items():
        if counts:
            done = ", ".join(f"{k} {v}" for k, v in counts.items() if v and k != "frames")
            print(f"faults {direction.replace('_', ' ')}: {counts['frames']} frames, "
                  f"{done or 'none hit'}")
    for event in faults.get("events", []):
        print(f"fault at t = {event['t']:g} s: {event['fault']}")
    det = faults.get("bench_detected") or {}
    print(f"bench saw: watchdog trips {det.get('watchdog_trips')}, "
          f"{len(det.get('failsafe_events') or [])} failsafe entries/exits")


def print_report(summary: dict) -> None:
    """The Table 3 row, the real-time quality, the faults and the verdict of a run."""
    _print_metrics(summary)
    _print_spectra(summary)
    _print_timing(summary)
    _print_faults(summary)
    print(Verdict(**summary["verdict"]).line())
