"""The sensor frames the ECU refuses as implausible, as the bench sees them.

The ECU refuses a Sensors (or SensorsTrueVel) frame whose values, as the frame carries them,
lie outside the range of :class:`ecu.plausibility.SensorLimits`: it counts the frame, does
not answer it and sets ``EcuFault.IMPLAUSIBLE`` in its status. The bench knows what it sent,
so it tallies the same refusals per signal, offline (where the in-process ECU refuses them
the same way) and in real time (beside the ECU's own count), and the verdict says which
signal left which range.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping

from can_protocol import load_database
from ecu.plausibility import SensorLimits

__all__ = ["EcuRefusals"]

#: The frames the ECU checks for plausibility.
_FRAMES = ("Sensors", "SensorsTrueVel")


@functools.cache
def _units() -> dict[str, str]:
    """The unit of each signal of the frames the ECU reads (the shipped DBC)."""
    db = load_database()
    return {s.name: s.unit or "" for name in _FRAMES
            for s in db.get_message_by_name(name).signals}


class EcuRefusals:
    """Frames refused as implausible, by frame and by signal, and when (simulated time)."""

    def __init__(self, limits: SensorLimits | None = None):
        self.limits = limits or SensorLimits()
        self.frames: dict[str, int] = {}  # frame name -> frames refused
        self.by_signal: dict[str, int] = {}  # signal -> frames refused with it out of range
        self.first_at_s: float | None = None
        self.last_at_s: float | None = None

    def refused(self, frame: str, values: Mapping[str, float], t: float) -> bool:
        """Whether the ECU refuses ``frame`` carrying ``values`` (as decoded) sent at ``t``
        [s]; a refusal is counted."""
        bad = self.limits.implausible(values)
        if not bad:
            return False
        self.frames[frame] = self.frames.get(frame, 0) + 1
        for name in bad:
            self.by_signal[name] = self.by_signal.get(name, 0) + 1
        if self.first_at_s is None:
            self.first_at_s = t
        self.last_at_s = t
        return True

    def to_json(self, ecu_summaries: list[dict] | None = None) -> dict | None:
        """The summary's ``ecu_refused`` (None: nothing refused): the frames the bench sent
        that the ECU refuses, by frame and by signal, the range it accepts, the span; with
        the ECU processes' own summaries, every refusal they counted of those frames, by
        kind (``ecu_counted``)."""
        counted = None
        if ecu_summaries:
            counted = {}
            for ecu in ecu_summaries:
                by_message = (ecu.get("rejected") or {}).get("by_message") or {}
                for frame in _FRAMES:
                    for kind, n in (by_message.get(frame) or {}).items():
                        into = counted.setdefault(frame, {})
                        into[kind] = into.get(kind, 0) + int(n)
        if not self.frames and not any(k.get("implausible") for k in (counted or {}).values()):
            return None
        units = _units()
        part = {"frames": dict(self.frames), "by_signal": dict(self.by_signal),
                "accepted_range": {n: f"+-{self.limits.limit(n):g} {units.get(n, '')}".strip()
                                   for n in self.by_signal},
                "first_at_s": None if self.first_at_s is None else round(self.first_at_s, 6),
                "last_at_s": None if self.last_at_s is None else round(self.last_at_s, 6)}
        if counted is not None:
            part["ecu_counted"] = counted
        return part
