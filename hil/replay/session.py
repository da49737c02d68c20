"""One replay from start to end: read the run, feed its frames to the ECU, pair the answers,
compare, write the report. ``replay_run`` is the library entry behind ``hil-run replay``."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

from can_protocol.bus_options import CanBusOptions
from hil.ecu_link.bus_choice import choose_bus, open_bus
from hil.errors import ConfigError
from hil.record.folder import check_folder, empty_folder, folder_beside
from hil.replay.answers import BENCH_FRAMES, first_answered, pair_answers
from hil.replay.clock import ecu_clock
from hil.replay.compare import check_tolerances, compare, write_report
from hil.replay.drivers import Event, replay_external, replay_in_process
from hil.replay.recording import RecordedRun, load_run, sensor_sim_times
from rt_process import prepare_realtime, release_realtime

ECU_KINDS = ("in-process", "external")
Say = Callable[[str], None]


def _external(run: RecordedRun, feed: list, bus_options: CanBusOptions, say: Say,
              realtime: bool) -> tuple[list[Event], dict]:
    """Send ``feed`` to the ECU on the bus (SCHED_FIFO and mlockall where permitted, as a
    run does, so that the spacing holds on a busy machine), CAN FD when it holds CAN FD
    frames; the events and the bus as summary.json records it."""
    choice = choose_bus(bus_options, private_group=False,
                        needs_fd=any(m.is_fd for m in feed))
    say(f"bus: {choice.interface} '{choice.channel}'{' CAN FD' if choice.options.fd else ''}"
        f" ({choice.reason}); sending {len(feed)} frames at their recorded spacing "
        f"({feed[-1].timestamp - feed[0].timestamp:.1f} s)")
    bus = open_bus(choice)
    for note in prepare_realtime(None) if realtime else []:
        say(f"real time: {note}")
    try:
        return (replay_external(bus, feed, {run.codec().frame_id("CurrentCommand")}),
                choice.to_json())
    finally:
        if realtime:
            release_realtime()
        bus.shutdown()


def replay_folder(run: Path, out: Path | None, overwrite: bool) -> Path:
    """The folder a replay of ``run`` writes into (checked, not made): ``out``, refused when
    it is or holds the run, or holds anything without ``overwrite``; else a new folder beside
    the run."""
    if out is None:
        if overwrite:
            raise ConfigError("--overwrite applies to the folder given with --out; the "
                              "default replay folder is always a new one")
        return folder_beside(run, "replay")
    out = Path(out)
    if out.resolve() == run.resolve() or run.resolve().is_relative_to(out.resolve()):
        raise ConfigError(f"--out '{out}' holds the run being replayed; a replay writes into "
                          "a folder of its own")
    check_folder(out, overwrite)
    return out


def replay_run(folder: Path, *, ecu: str = "in-process", controller: str | None = None,
               tolerances: Mapping[str, float] | None = None, trace: Path | None = None,
               bus_options: CanBusOptions | None = None, out: Path | None = None,
               overwrite: bool = False, realtime: bool = True, say: Say = print) -> dict:
    """Replay the run in ``folder`` to an ECU; return (and write to a folder of its own:
    ``out``, empty or ``overwrite``, default a new ``<run>_replay`` beside the run) the report
    of :func:`hil.replay.compare.compare`."""
    if ecu not in ECU_KINDS:
        raise ConfigError(f"--ecu takes {' or '.join(ECU_KINDS)}, not '{ecu}'")
    if ecu == "external" and controller:
        raise ConfigError("--controller applies to --ecu in-process; an external ECU runs "
                          "its own law")
    tolerances = check_tolerances(tolerances or {})
    out = replay_folder(Path(folder), out, overwrite)
    run = load_run(Path(folder), trace)
    codec = run.codec()
    start = first_answered(run.frames, codec)
    record = run.frames[start:]
    bench_ids = {codec.frame_id(n) for n in BENCH_FRAMES}
    fed = [k for k, m in enumerate(record) if m.arbitration_id in bench_ids]
    feed = [record[k] for k in fed]
    if not any(m.arbitration_id == codec.frame_id("Sensors") for m in feed):
        raise ConfigError(f"{run.trace_path} holds no Sensors frames to replay")
    law = controller or run.ecu_parameters["law"]
    say(f"replay of {run.folder} ({run.trace_path.name}, {len(run.frames)} frames): "
        f"{len(feed)} bench frames to {law} ({ecu}; ECU from {run.ecu_source})"
        + (f", {start} frames before the ECU's first answer left out" if start else ""))
    if ecu == "in-process":
        clock = ecu_clock(record, codec, run.node_config().watchdog)
        events = replay_in_process(run, feed, [clock[k] for k in fed], controller)
        bus = None
    else:
        events, bus = _external(run, feed, bus_options or CanBusOptions(), say, realtime)
    recorded = pair_answers(((m.timestamp, m) for m in record), codec)
    replayed = pair_answers(events, codec)
    tail = recorded.unanswered_tail(record[-1].timestamp, run.node_config().watchdog)
    keep = len(recorded.answers) - tail
    sim = sensor_sim_times(record, codec, 1.0 / run.node_config().rate)[:keep]
    report = compare(recorded.head(keep), replayed.head(keep), tolerances, sim)
    report.update({"run": str(run.folder), "trace": str(run.trace_path), "ecu": ecu,
                   "controller": law, "recorded_controller": run.ecu_parameters["law"],
                   "ecu_parameters_from": run.ecu_source, "frames_left_out": start,
                   "sensor_frames_at_the_end_left_out": tail, "bus": bus})
    if overwrite and out.is_dir():
        empty_folder(out)
    path = write_report(out, report, recorded.head(keep), replayed.head(keep), sim)
    report["report"] = str(path)
    return report
