"""What a run's verdict says of its bus: only a run whose bus was clean is ``completed``.

Every frame a node refused or did not trust degrades the run, named by node and kind
(docs/can.md, "A second sender"), from the counts of the summary's ``can`` (the bench) and
``ecu`` (the ECU process) entries:

- a second sender on an ID a node receives (``intrusion``: interleaved sequences, duplicate
  counters, frames faster than the cycle), with the frames that node refused on the ID and
  the time it spent on its failsafe: ``another sender on CurrentCommand 0x100 (seen by the
  bench: interleaved 3): 35 frames refused, failsafe 32 ms``;
- frames someone else sent on a node's own ID (``own_id``): on the ECU's IDs they are never
  the ECU's; the verdict says who sent them;
- SecOC's refusals (bad MAC, not secured, replayed, untimely);
- any other refusal (a wrong CRC or length, an implausible value, an answer to a Sensors
  frame never sent, a frame of an ID nobody consumes).

Timing refusals (an answer read too late, a Sensors frame that waited too long in the ECU's
socket) are the nodes' lateness, not the bus's: they are named where they cost failsafe
ticks (:mod:`hil.record.verdict`).
"""

from __future__ import annotations

#: Refusals that say a node was late, not that the bus carried something wrong.
TIMING_KINDS = frozenset({"late_answer", "stale_input"})
#: SecOC's refusals, as the verdict names them.
SECOC_KINDS = {"bad_mac": "bad MAC", "not_secured": "not secured", "replayed": "replayed",
               "untimely": "stale freshness"}
#: Refusals named in the intrusion's own reason.
_INTRUSION_KINDS = frozenset({"untrusted", "own_id"})


def bus_reasons(can: dict, ecus: list[dict], step_s: float | None,
                commands_named: bool = False) -> list[str]:
    """Why the bus of a run was not clean, from the bench's ``can`` summary and the ECUs'
    summaries, node by node (``step_s`` [s]: the tick; ``commands_named``: the bench's
    refused commands are named already, beside the gap they left; SecOC's are named
    anyway)."""
    reasons = []
    for part, who in ((can, "the bench"), *((e, "the ECU") for e in ecus)):
        reasons += _intrusion_reasons(part, who, step_s)
        reasons += _refusal_reasons(part, who, commands_named and who == "the bench")
    return reasons


def command_id_intruded(can: dict, ecus: list[dict]) -> bool:
    """True when a second sender used the commands' ID: seen by the bench on it, or heard
    by the ECU on its own ID (frames it did not send)."""
    return any(((part.get("intrusion") or {}).get("CurrentCommand") or {}).get("marks")
               for part in (can, *ecus))


def _intrusion_reasons(part: dict, who: str, step_s: float | None) -> list[str]:
    out = []
    refused = (part.get("rejected") or {}).get("by_message") or {}
    for message, entry in sorted((part.get("intrusion") or {}).items()):
        marks = {k: v["count"] for k, v in entry.get("marks", {}).items()
                 if k not in SECOC_KINDS}
        if not marks:
            continue
        where = f"{message} {entry.get('id', '')}".strip()
        kinds = ", ".join(f"{k.replace('_', ' ')} {n}" for k, n in sorted(marks.items()))
        if set(marks) == {"own_id"}:
            owner = "the bench's" if who == "the bench" else "the ECU's"
            out.append(f"another sender on {owner} own ID {where} (heard by {who}): "
                       f"{marks['own_id']} frames {who} did not send")
            continue
        text = f"another sender on {where} (seen by {who}: {kinds})"
        n = sum(v for k, v in refused.get(message, {}).items() if k not in TIMING_KINDS)
        text += f": {n} frames refused"
        failsafe_ms = _failsafe_ms(part, message, entry, step_s)
        if failsafe_ms:
            text += f", failsafe {failsafe_ms:.0f} ms"
        out.append(text)
    return out


def _failsafe_ms(part: dict, message: str, entry: dict, step_s: float | None) -> float:
    """The time a node spent on its failsafe because ``message`` was untrusted [ms]: the
    bench's untrusted ticks (commands), the ECU's time without trusted Sensors."""
    if "untrusted_ticks" in part:
        ticks = part.get("untrusted_ticks") or 0
        return 1e3 * ticks * step_s if message == "CurrentCommand" and step_s else 0.0
    return float(entry.get("untrusted_ms") or 0.0) if message.startswith("Sensors") else 0.0


def _refusal_reasons(part: dict, who: str, skip_commands: bool) -> list[str]:
    rejected = part.get("rejected") or {}
    secoc, other = [], []
    for message, kinds in sorted((rejected.get("by_message") or {}).items()):
        named = skip_commands and message == "CurrentCommand"
        for kind, n in sorted(kinds.items()):
            if kind in SECOC_KINDS:
                secoc.append(f"{message} {SECOC_KINDS[kind]} {n}")
            elif not named and kind not in TIMING_KINDS | _INTRUSION_KINDS:
                other.append(f"{message} {kind.replace('_', ' ')} {n}")
    foreign = rejected.get("foreign_ids") or {}
    other += [f"foreign ID {key} {n}" for key, n in sorted(foreign.items())]
    if rejected.get("undecodable"):
        other.append(f"undecodable {rejected['undecodable']}")
    out = []
    if secoc:
        out.append(f"SecOC refused at {who}: " + ", ".join(secoc))
    if other:
        out.append(f"frames refused at {who}: " + ", ".join(other))
    return out
