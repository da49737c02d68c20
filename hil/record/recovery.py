"""A run folder whose process ended without writing its verdict (SIGKILL, the OOM killer, a
crash, the machine losing power): what was recorded as the run went is on disk (the raw
``channels.f64`` + ``channels.json``, ``candump.log``), but ``summary.json`` says
``running``. :func:`recover` turns such a folder into a normal one: ``channels.mf4`` (and the
baseline's) from the raw rows, the trace format the run asked for from ``candump.log``, and
the summary ``stopped`` with the reason ``killed``, the phase it was in and the span covered.

A run records who writes its folder (:func:`process_identity`: pid, host, boot, the
process's start time) in its first summary; :func:`run_alive` tells from that whether the
writer still runs, and a folder whose run is alive is left alone.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import socket
from collections.abc import Callable
from pathlib import Path

from can_protocol import FrameCodec, load_database
from can_protocol.errors import TraceError
from can_protocol.trace import read_trace
from hil.config import flat_config
from hil.errors import ConfigError
from hil.record.channels import RAW_NAME, close_raw_channels, has_raw_channels, load_channels
from hil.record.metrics import baseline_comparison, metrics_span, run_metrics
from hil.record.summary import read_summary, write_summary
from hil.record.trace import CANDUMP_NAME, cut_to_whole_lines, trace_from_candump
from hil.record.verdict import Verdict, stopped

#: What ``stopped_by`` says of a run that was killed.
KILLED_BY = "system"
KILLED_REASON = "killed"
_BOOT_ID = Path("/proc/sys/kernel/random/boot_id")


class RunStillRunning(ConfigError):
    """The folder's run is still being written by a live process."""


def _boot_id() -> str | None:
    try:
        return _BOOT_ID.read_text().strip()
    except OSError:
        return None


def _start_ticks(pid: int) -> int | None:
    """The process's start time since boot [clock ticks] (/proc/PID/stat, field 22): with the
    pid, it names one process (a pid is reused, its start time is not)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return int(stat.rsplit(")", 1)[1].split()[19])


def process_identity() -> dict:
    """Who this process is: pid, host, boot id and start time (for :func:`run_alive`)."""
    pid = os.getpid()
    return {"pid": pid, "host": socket.gethostname(), "boot_id": _boot_id(),
            "start_ticks": _start_ticks(pid)}


def run_alive(process: dict | None) -> bool | None:
    """Whether the process ``process`` (:func:`process_identity`) still runs: True, False,
    or None when it cannot be told from here (another host, or no process recorded)."""
    if not isinstance(process, dict) or not isinstance(process.get("pid"), int):
        return None
    if process.get("host") != socket.gethostname():
        return None
    if process.get("boot_id") and process["boot_id"] != _boot_id():
        return False  # the machine was restarted since
    ticks = _start_ticks(process["pid"])
    if ticks is None:
        return False
    return process.get("start_ticks") in (None, ticks)


def killed(summary: dict) -> bool:
    """True when ``summary`` says running and its process is gone (or was never named)."""
    return summary.get("status") == "running" and run_alive(summary.get("process")) is not True


def _refuse_alive(folder: Path, summary: dict, force: bool) -> None:
    process = summary.get("process") or {}
    alive = run_alive(process)
    if alive:
        raise RunStillRunning(f"{folder}: its run is still going (process {process['pid']} "
                              f"on {process['host']}, phase {summary.get('phase', '?')}); "
                              "left alone")
    if alive is None and process and not force:
        raise RunStillRunning(f"{folder}: its run was started on {process.get('host')}, "
                              "whose processes this machine cannot see; left alone (recover "
                              "it there, or with --force once it has ended)")


def recover(folder: Path, say: Callable[[str], None] = print, force: bool = False) -> dict:
    """Recover a killed run's folder (see the module's docstring); its new summary. A folder
    that is not running is returned as it is; RunStillRunning when its run is alive."""
    folder = Path(folder)
    summary = read_summary(folder)
    if summary["status"] != "running":
        return summary
    _refuse_alive(folder, summary, force)
    config = flat_config(summary.get("config"))
    csv = bool(config.get("channels_csv"))
    files = []
    if (folder / CANDUMP_NAME).is_file():
        summary["candump_cut_bytes"] = cut_to_whole_lines(folder / CANDUMP_NAME)
    t0 = _t0_from_heartbeats(folder, config)
    for where in (folder, folder / "baseline"):
        if has_raw_channels(where):
            last_written = (where / RAW_NAME).stat().st_mtime
            files.append(str(close_raw_channels(where, csv=csv, t0_wall_s=t0 if where ==
                                                folder else None).relative_to(folder)))
            if where == folder:
                summary["last_written"] = _iso(last_written)
    trace = trace_from_candump(folder, config.get("trace_format"), config.get("dbc"), t0)
    files += [str(trace.relative_to(folder))] if trace else []
    verdict = _fill_killed(folder, summary, files)
    write_summary(folder, summary)
    say(f"{folder}: recovered: {verdict.line()}; {summary['ticks_recorded']} ticks recorded")
    return summary


def _t0_from_heartbeats(folder: Path, config: dict) -> float | None:
    """Tick 0's deadline [s since the epoch] of a killed real-time run, from the bench's
    first heartbeat after it in ``candump.log``: BenchStatus carries the simulated time at the
    end of its tick k, (k + 1) h, and leaves just after tick k's deadline, t0 + k h (within
    the tick's lateness). None without such a frame (offline, or killed before tick 1)."""
    log = folder / CANDUMP_NAME
    if not log.is_file():
        return None
    dbc = config.get("dbc")
    codec = FrameCodec(load_database(dbc)) if dbc else FrameCodec()
    status, h = codec.frame_id("BenchStatus"), 1.0 / float(config.get("rate_hz") or 1000.0)
    try:
        frames = read_trace(log)
    except TraceError:
        return None
    for msg in frames:
        if msg.arbitration_id == status and not msg.is_rx:
            try:
                sim_time = float(codec.decode_payload("BenchStatus", msg.data)["sim_time"])
            except Exception:  # a frame this DBC does not read (SecOC's layout): the next
                continue
            if sim_time > 0:
                return msg.timestamp - sim_time + h
    return None


def _iso(stamp: float) -> str:
    return _dt.datetime.fromtimestamp(stamp).isoformat(timespec="seconds")


def _fill_killed(folder: Path, summary: dict, files: list[str]) -> Verdict:
    """The metrics of what was recorded, the span covered and the ``killed`` verdict."""
    phase = summary.pop("phase", "start-up")
    planned = float(summary.get("duration_s") or 0.0)
    channels = load_channels(folder) if (folder / "channels.mf4").is_file() else {}
    if channels and channels["t"].size and phase in ("baseline", "start-up"):
        phase = "run"  # ticks ran: the bench had passed start-up (not written in real time)
    summary["metrics"] = run_metrics(channels) if channels else {}
    summary["metrics_span"] = metrics_span(channels, planned)
    summary["ticks_recorded"] = int(channels["t"].size) if channels else 0
    base_folder = folder / "baseline"
    if phase != "baseline" and summary["metrics"] and (base_folder / "channels.mf4").is_file():
        base = load_channels(base_folder)
        summary["baseline"] = {"controller": "passive",
                               "recorded": metrics_span(base, planned),
                               **baseline_comparison(channels, base, (None, None),
                                                     summary["metrics"], planned)}
    at_s = summary["metrics_span"]["to_s"] if summary["ticks_recorded"] else None
    verdict = stopped(KILLED_BY, KILLED_REASON, at_s)
    verdict.phase = phase
    summary["status"] = verdict.status
    summary["verdict"] = verdict.to_json()
    summary["stop_reason"] = KILLED_REASON
    summary["recovered"] = {
        "at": _dt.datetime.now().isoformat(timespec="seconds"), "phase": phase,
        "how": "the run's process ended without writing its verdict (SIGKILL, a crash or a "
               "power loss); the records it had written were closed by hil-run recover",
        "files": files, "trace": CANDUMP_NAME if (folder / CANDUMP_NAME).is_file() else None,
        "ecu_summary": _ecu_summary(folder, summary)}
    return verdict


def _ecu_summary(folder: Path, summary: dict) -> str | None:
    """The spawned ECU's own summary, when it wrote one as the bench died (its parent-death
    signal is SIGTERM): taken into the run's summary as ``ecu``."""
    path = folder / "ecu_summary.json"
    try:
        summary["ecu"] = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return path.name


def recover_if_killed(folder: Path, say: Callable[[str], None] = print) -> None:
    """What a command that opens a run folder does first: a killed run is recovered, after
    saying so; a run still going is refused (RunStillRunning); anything else is left as it
    is."""
    try:
        summary = read_summary(folder)
    except ConfigError:
        return  # the command says itself what it misses
    if summary.get("status") != "running":
        return
    _refuse_alive(Path(folder), summary, force=False)
    process = summary.get("process") or {}
    who = f"process {process['pid']} is gone" if process.get("pid") else "no process named"
    say(f"{folder}: its summary says running, but {who}: the run was killed; recovering it "
        "first (hil-run recover)")
    recover(folder, say)
