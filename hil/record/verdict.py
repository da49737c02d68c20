"""The verdict of a run: one word in ``summary.json``'s ``status`` and the exit code.

- ``completed`` (exit 0): the run reached its end and real time held.
- ``degraded`` (exit 3, or 0 with ``--accept-degraded``): it reached its end, but real time
  held only in part: overruns above the limit (default 100 per 10,000 ticks, 1 %), failsafe
  ticks, watchdog trips, command frames lost or rejected, sensor values saturated to the
  DBC's range, sensor frames the ECU refused as implausible, an ECU process that died; or
  its bus was not clean: a second sender seen by either node, any frame SecOC or another
  check refused (:mod:`hil.record.bus_verdict`).
- ``stopped`` (exit 4; 130 when the user stopped it): the plant ended the run (FMU Discard or
  terminate, an output NaN or Inf), the user did (SIGINT/SIGTERM), or the overrun policy
  (``--max-overruns``); with the reason and the simulated time.
- ``failed`` (exit 2): an error, with its one-line message and the phase it happened in
  (check, baseline, start-up, run, write-up).

What degrades a run is read from the measured counts of the real-time summary (see
:func:`degradation_reasons`); nothing here is assumed.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from hil.record.bus_verdict import bus_reasons, command_id_intruded

EXIT_CODES = {"completed": 0, "failed": 2, "degraded": 3, "stopped": 4}
EXIT_USER_STOP = 130
PHASES = ("check", "baseline", "start-up", "run", "write-up")


@dataclass
class Verdict:
    """How a run ended. ``at_s`` is the simulated time of a stop [s]."""

    status: str
    reasons: list[str] = field(default_factory=list)
    phase: str | None = None
    stopped_by: str | None = None  # "plant", "user" or "overrun policy"
    at_s: float | None = None

    def exit_code(self, accept_degraded: bool = False) -> int:
        """The process exit code of this verdict."""
        if self.status == "degraded" and accept_degraded:
            return 0
        if self.status == "stopped" and self.stopped_by == "user":
            return EXIT_USER_STOP
        return EXIT_CODES[self.status]

    def line(self) -> str:
        """One line for the terminal: ``run degraded: 3 failsafe ticks; ...``."""
        where = f" at t = {self.at_s:.3f} s" if self.at_s is not None else ""
        phase = f" in phase {self.phase}" if self.phase else ""
        why = "; ".join(self.reasons)
        return f"run {self.status}{phase}{where}" + (f": {why}" if why else "")

    def to_json(self) -> dict:
        return {k: v for k, v in asdict(self).items() if v not in (None, [])}


def stopped(by: str, reason: str, at_s: float | None) -> Verdict:
    """The plant, the user or the overrun policy ended the run."""
    return Verdict("stopped", [reason], stopped_by=by, at_s=at_s)


def failed(phase: str, message: str) -> Verdict:
    """An error in ``phase`` (one of :data:`PHASES`)."""
    return Verdict("failed", [message.splitlines()[0] if message else "error"], phase=phase)


def degradation_reasons(summary: dict, overrun_limit_per_10k: float) -> list[str]:
    """Why a run that reached its end did not keep real time, from its measured counts."""
    reasons = []
    rt = summary.get("realtime") or {}
    if rt.get("overruns_per_10k", 0) > overrun_limit_per_10k:
        reasons.append(f"{rt['overruns']} overruns in {rt['ticks']} ticks "
                       f"({rt['overruns_per_10k']:g} per 10,000, limit "
                       f"{overrun_limit_per_10k:g})")
    can = summary.get("can") or {}
    for key, what in (("failsafe_ticks", "failsafe ticks"),
                      ("watchdog_trips", "watchdog trips")):
        if can.get(key):
            reasons.append(f"{can[key]} {what}")
    if can.get("failsafe_ticks") or can.get("watchdog_trips"):
        reasons += _ecu_held_up(summary.get("ecu"))
        silences = rt.get("silences") or {}
        if silences.get("count"):
            reasons.append(silences_text(silences))
            steal = steal_text(rt.get("platform_s"))
            reasons += [steal] if steal else []
    reasons += ecu_refusal_reasons(summary.get("ecu_refused"))
    ecus = ecu_summaries(summary.get("ecu"))
    commands = _command_frame_reasons(can, command_id_intruded(can, ecus))
    reasons += commands + bus_reasons(can, without_out_of_range(ecus, summary.get(
        "ecu_refused")), summary.get("step_s"), bool(commands))
    saturated = can.get("saturated") or {}
    if saturated:
        reasons.append("sensor values saturated to the DBC range: " + ", ".join(
            f"{name} {n}x" for name, n in saturated.items()))
    reasons += summary.get("ecu_exits", [])
    for event in (summary.get("faults") or {}).get("events", []):
        if event.get("fault") == "ECU process killed":
            reasons.append(f"ECU process killed at t = {event['t']:g} s (fault injection)")
    return reasons


def ecu_refusal_reasons(refused: dict | None) -> list[str]:
    """The sensor frames the ECU refused as implausible (``summary["ecu_refused"]``, see
    :mod:`hil.ecu_link.ecu_refusals`), in words: how many, which signal beyond which range,
    when, and what the ECU itself counted."""
    if not refused:
        return []
    counted = refused.get("ecu_counted")
    frames = refused.get("frames") or {f: k["implausible"] for f, k in (counted or {}).items()
                                       if k.get("implausible")}
    ranges = refused.get("accepted_range") or {}
    signals = ", ".join(f"{name} beyond {ranges.get(name, '?')} in {n}"
                        for name, n in (refused.get("by_signal") or {}).items())
    text = (" and ".join(f"{n} {frame} frames" for frame, n in frames.items())
            + f" outside the range the ECU accepts ({signals}; ecu/plausibility.py), refused "
            "by it as implausible (a refused Sensors frame is not answered)")
    if refused.get("first_at_s") is not None:
        text += f", t = {refused['first_at_s']:g} .. {refused['last_at_s']:g} s"
    if counted is not None:
        own = {f: k.get("implausible", 0) for f, k in counted.items() if k.get("implausible")}
        others = {kind: n for k in counted.values() for kind, n in k.items()
                  if kind != "implausible"}
        if own != frames or others:
            text += " (the ECU counted " + (", ".join(
                f"{n} {frame}" for frame, n in own.items()) or "none") + " as implausible"
            if others:
                text += (f", and refused {sum(others.values())} more first by an earlier "
                         "check (" + ", ".join(f"{kind.replace('_', ' ')} {n}" for kind, n in
                                               sorted(others.items()))
                         + "): a refused frame leaves the counter sequence where it was")
            text += ")"
    return [text]


#: How the ECU refuses a frame the bench sent outside its range: as implausible, or first by
#: its E2E counter check (a refused frame leaves the counter sequence where it was).
_OUT_OF_RANGE_KINDS = ("implausible", "repeated", "wrong_sequence")


def without_out_of_range(ecus: list[dict], refused: dict | None) -> list[dict]:
    """The ECU summaries without the refusals ``refused`` (``summary["ecu_refused"]``)
    accounts for, named by :func:`ecu_refusal_reasons`: each frame the bench sent outside
    the ECU's range once, as implausible first, else as refused by its counter check; what
    is left is the bus's (:func:`hil.record.bus_verdict.bus_reasons`)."""
    left = dict((refused or {}).get("frames") or {})
    if not any(left.values()):
        return ecus
    out = []
    for ecu in ecus:
        rejected = ecu.get("rejected") or {}
        by_message = {}
        for message, kinds in (rejected.get("by_message") or {}).items():
            kinds = dict(kinds)
            for kind in _OUT_OF_RANGE_KINDS:
                take = min(kinds.get(kind, 0), left.get(message, 0))
                if take:
                    kinds[kind] -= take
                    left[message] -= take
                if kind in kinds and not kinds[kind]:
                    del kinds[kind]
            if kinds:
                by_message[message] = kinds
        out.append({**ecu, "rejected": {**rejected, "by_message": by_message}})
    return out


def ecu_summaries(ecu: object) -> list[dict]:
    """The ECU summaries of a run's ``ecu`` entry: one dict, or a list (an ECU restarted),
    without the ECUs that left none."""
    return [e for e in (ecu if isinstance(ecu, list) else [ecu]) if isinstance(e, dict)]


def _ecu_held_up(ecu: object) -> list[str]:
    """Who the failsafe is owed to, when the ECU says it was held up itself (its process did
    not run while the sensor frames came: the platform, not the bench or the bus). ``held_up``
    counts the runs of frames it read too late to answer; older summaries have only the
    failsafe entries those caused."""
    ecus = ecu_summaries(ecu)
    reasons = []
    held, worst = ecu_hold_ups(ecus)
    if held:
        reasons.append(f"the ECU was held up {held} time(s) (a sensor frame waited up to "
                       f"{worst:.1f} ms in its socket): its platform, not the bench or the bus")
    paused, longest = ecu_pauses(ecus)
    if paused:
        reasons.append(f"the ECU's process was not run {paused} time(s), up to {longest:.1f} "
                       "ms (its CPU paused; its watchdog does not count those spans)")
    return reasons


def ecu_hold_ups(ecus: list[dict]) -> tuple[int, float]:
    """Runs of sensor frames the ECUs read too late to answer (older summaries: the failsafe
    entries those caused), and the longest wait of a sensor frame in a socket [ms]."""
    n = sum(int(e.get("held_up") or e.get("failsafe_entries_held_up") or 0) for e in ecus)
    return n, max((float(e.get("held_up_max_ms") or 0.0) for e in ecus), default=0.0)


def ecu_pauses(ecus: list[dict]) -> tuple[int, float]:
    """Waits of the ECUs that ended more than ``ecu.node.NOT_RUN_S`` late (their processes
    not run), and the longest of them [ms]."""
    paused = [e["not_run"] for e in ecus if (e.get("not_run") or {}).get("count")]
    return (sum(p["count"] for p in paused),
            max((float(p["max_ms"]) for p in paused), default=0.0))


def silences_text(silences: dict) -> str:
    """The bench's silences (``realtime.silences``) in words: how many, the longest, and
    where the longest listed one went (inside a tick, or between ticks) and whether the loop
    thread ran through it (busy) or not (waiting, or held by the OS or the hypervisor)."""
    n, listed = silences["count"], silences.get("listed") or []
    text = (f"the bench sent no Sensors frame for {silences['threshold_ms']:g} ms or longer "
            f"{n} time(s), the longest {silences['longest_ms']:g} ms")
    if listed:
        worst = max(listed, key=lambda g: g["ms"])
        text += (f" (at t = {worst['at_s']:g} s: {worst['in_tick_ms']:g} ms in the tick, "
                 f"{worst['between_ticks_ms']:g} ms between ticks; {_silence_cause(worst)})")
    return text


def _silence_cause(gap: dict) -> str:
    """Who a silence (one entry of ``realtime.silences.listed``) is owed to, in words."""
    between = gap["between_ticks_ms"] >= gap["in_tick_ms"]
    ran = gap.get("ran_ms")
    if ran is None:  # a summary from before the thread's CPU time was recorded
        return ("held from outside (its platform) while it waited for the deadline"
                if between else "inside the tick before it")
    ran_text = f"its loop thread ran {ran:g} ms of it"
    if ran >= 0.5 * gap["ms"]:  # a VM's host that stops the vCPU is charged to the thread
        return (f"{ran_text}, on its CPU all along: the bench busy, or its CPU stopped under "
                "it (a VM's host)")
    if between:
        return (f"{ran_text}: held from outside (the OS or the hypervisor) while it waited "
                "for the deadline")
    return (f"{ran_text}, inside the tick before it: waiting (e.g. for a late ECU) or held "
            "from outside (the OS or the hypervisor)")


#: How the roles of ``realtime.platform_s`` are written in a sentence.
_ROLE_NAMES = {"bench": "bench", "ecu": "ECU"}


def steal_text(platform_s: dict | None) -> str | None:
    """The hypervisor's steal on the run's CPUs over the ticks (``realtime.platform_s``) in
    words; None when it took nothing (or the machine does not say)."""
    taken = [(role, f) for role, f in (platform_s or {}).items() if f.get("steal")]
    if not taken:
        return None
    return ("the hypervisor ran something else on " + " and ".join(
        f"the {_ROLE_NAMES.get(role, role)}'s CPU {f['cpu']} for {f['steal']:g} s"
        for role, f in taken)
        + " during the ticks (steal)")


def lost_command_frames(can: dict) -> int:
    """Command frames missing from the E2E sequence of a run's ``can`` summary. Answers the
    bench read and refused as late are not among them: they stay in the sequence (they are
    counted in ``can.rejected``, and the held command stayed, like a late tick within the
    overrun limit)."""
    return int(((can.get("e2e") or {}).get("CurrentCommand") or {}).get("lost_frames") or 0)


def _command_frame_reasons(can: dict, intruded: bool = False) -> list[str]:
    """The command frames that went missing from the E2E sequence or came broken, and the
    frames the bench read and refused (by kind: a refused frame other than a late answer
    leaves a gap in the sequence too). With a second sender on the ID (``intruded``) the
    gaps and repeats are not the ECU's: said so."""
    cmd = (can.get("e2e") or {}).get("CurrentCommand") or {}
    refused = ((can.get("rejected") or {}).get("by_message") or {}).get("CurrentCommand") or {}
    bad = {k: cmd.get(k, 0) for k in ("lost_frames", "wrong_crc", "repeated")}
    if not any(bad.values()):
        return []
    reason = "command frames " + ", ".join(f"{k.replace('_', ' ')} {v}"
                                           for k, v in bad.items() if v)
    if refused:
        reason += " (read and refused: " + ", ".join(
            f"{kind.replace('_', ' ')} {n}" for kind, n in sorted(refused.items())) + ")"
    if intruded:
        reason += " on an ID another sender used too: not counted against the ECU"
    return [reason]


def verdict_of(summary: dict, overrun_limit_per_10k: float) -> Verdict:
    """The verdict of a run that ended without an error, from its summary."""
    stop = summary.get("stop")
    if stop:
        return stopped(stop["by"], stop["reason"], stop.get("at_s"))
    reasons = degradation_reasons(summary, overrun_limit_per_10k)
    return Verdict("degraded", reasons) if reasons else Verdict("completed")
