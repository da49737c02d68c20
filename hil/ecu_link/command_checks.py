"""What the bench checks before it applies a command, beyond E2E (docs/hil.md, "Receiving"),
in this order:

- **Range (plausibility)**: the current must lie in [0, I_max] and the damping in
  [c_min, c_max] of the plant. Policy: a command outside is rejected (never saturated, since
  a value outside the range says the frame cannot be trusted), counted, and the previous
  command stays held; the watchdog ends the hold as for a silent ECU.
- **Echo (freshness)**: a command is an answer only if its ``sensor_counter`` and
  ``sensor_crc`` name a Sensors frame the bench really sent, among the last ``window`` ones,
  and it was received after that frame was sent (an answer to an older one is late; one that
  names none of the last 4096 frames is unknown). A second answer to the same frame is
  taken (an ECU on its own clock, faster than the bench, computes twice on one sample; its
  E2E counter still has to move on) and counted as ``answers_repeated``.
  With the counter and the CRC of a frame whose values change every tick, an old command (a
  replay) or the answer to forged Sensors frames names none (but for a chance of 1 in 4096
  that its 12 bits match). The causality check keeps an old answer that waited in the socket
  (a flood's backlog) from passing for the answer to a newer frame whose counter and CRC
  happen to be the same; the ECU answers no Sensors frame older than the window.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from can_protocol.e2e import COUNTER_MODULO
from can_protocol.reception import ECHO_WINDOW
from can_protocol.secoc import SecOc, load_key

DEFAULT_ECHO_WINDOW = ECHO_WINDOW  # Sensors frames an answer may be late by
DEFAULT_DRAIN_FRAMES = 64  # frames read per tick at most
DEFAULT_DRAIN_FLOOR = 8  # frames read per tick however slow they are (a tick's own traffic)
DEFAULT_DRAIN_SHARE = 0.25  # of the period, the most a tick spends reading frames


@dataclass(frozen=True)
class CommandLimits:
    """The plant's range of commands: current [A] in [0, i_max], damping [N s/m] in
    [c_min, c_max]."""

    i_max: float = 3.5
    c_min: float = 1200.0
    c_max: float = 3500.0

    @classmethod
    def from_parameters(cls, params: Mapping[str, float]) -> CommandLimits:
        """From the plant's parameters (``I_max``, ``c_min``, ``c_max``; defaults where the
        plant has none)."""
        d = cls()
        return cls(float(params.get("I_max", d.i_max)), float(params.get("c_min", d.c_min)),
                   float(params.get("c_max", d.c_max)))

    def plausible(self, current: float, c_demand: float) -> bool:
        """True when both values lie in the plant's range."""
        return (math.isfinite(current) and 0.0 <= current <= self.i_max + 1e-9
                and math.isfinite(c_demand)
                and self.c_min - 1e-6 <= c_demand <= self.c_max + 1e-6)


class Echo(enum.Enum):
    """What a command's echo names."""

    PENDING = "pending"  # a recent Sensors frame not answered yet: an answer
    AGAIN = "again"  # a recent Sensors frame answered already: another answer (own clock)
    LATE = "late"  # a Sensors frame older than the window
    UNKNOWN = "unknown"  # no Sensors frame the bench sent


@dataclass
class _Sent:
    index: int
    wall_s: float
    answered: bool = False


#: Sensors frames remembered to tell a late answer from one to a frame never sent.
HISTORY = 4096


class SensorHistory:
    """The Sensors frames the bench sent, by (counter, CRC), to match answers against."""

    def __init__(self, window: int = DEFAULT_ECHO_WINDOW):
        if not 1 <= window < COUNTER_MODULO:
            raise ValueError(f"echo window must be 1..{COUNTER_MODULO - 1} frames, got {window}")
        self.window = window
        self._sent: dict[tuple[int, int], _Sent] = {}
        self._order: deque[tuple[int, int]] = deque()
        self._index = 0
        self._answered = 0  # index of the newest frame answered (or given up on)
        self._latest: tuple[int, int] | None = None

    def sent(self, counter: int, crc: int, wall_s: float) -> None:
        """A Sensors frame went out (its E2E counter and CRC, wall-clock send time [s])."""
        self._index += 1
        key = (counter, crc)
        self._sent[key] = _Sent(self._index, wall_s)  # a repeat of an old frame replaces it
        self._order.append(key)
        self._latest = key
        if len(self._order) > HISTORY:
            old = self._order.popleft()
            if self._sent.get(old) is not None and self._index - self._sent[old].index >= HISTORY:
                del self._sent[old]

    def match(self, counter: int, crc: int, received_s: float) -> tuple[Echo, float | None]:
        """What an echo received at ``received_s`` (wall clock [s]) names, and that frame's
        send time [s] (None for UNKNOWN)."""
        entry = self._sent.get((counter, crc))
        if entry is None:
            return Echo.UNKNOWN, None
        if self._index - entry.index >= self.window or received_s < entry.wall_s:
            return Echo.LATE, entry.wall_s
        return (Echo.AGAIN if entry.answered else Echo.PENDING), entry.wall_s

    def answer(self, counter: int, crc: int) -> None:
        """The frame with this counter and CRC got its answer."""
        entry = self._sent[(counter, crc)]
        entry.answered = True
        self._answered = max(self._answered, entry.index)

    def stop_awaiting(self) -> None:
        """No answer will come for the newest frame (fault injection harmed it or its
        answer): stop waiting for one."""
        latest = self._sent.get(self._latest) if self._latest is not None else None
        if latest is not None:
            latest.answered = True
            self._answered = latest.index

    @property
    def awaiting(self) -> bool:
        """True while the newest Sensors frame is not answered."""
        return self.behind > 0

    @property
    def behind(self) -> int:
        """Sensors frames sent after the newest one answered (0: the newest is answered, or
        none was sent)."""
        return self._index - self._answered if self._latest is not None else 0


@dataclass(frozen=True)
class ReceptionPolicy:
    """How the bench receives: range limits, SecOC (None: off), the per-tick read budget
    (frames, and seconds of wall clock once ``drain_floor`` frames are read: a slow process,
    a profiler or an emulated CPU, still reads a tick's own traffic), the echo window
    (Sensors frames) and the shortest cycle of the ECU's commands [s] (the tick, or the ECU's
    own period when shorter: the rate check of :mod:`can_protocol.intrusion`)."""

    limits: CommandLimits = field(default_factory=CommandLimits)
    secoc: SecOc | None = None
    drain_frames: int = DEFAULT_DRAIN_FRAMES
    drain_s: float = 0.00025
    drain_floor: int = DEFAULT_DRAIN_FLOOR
    echo_window: int = DEFAULT_ECHO_WINDOW
    cycle_s: float = 0.001

    @classmethod
    def for_run(cls, plant_parameters: Mapping[str, float], h: float,
                secoc_key: Path | None = None, readable_ok: bool = False,
                ecu_period_s: float | None = None) -> ReceptionPolicy:
        """The policy of a run: the plant's limits, a read budget of a quarter of the step
        ``h`` [s], SecOC with the key of ``secoc_key`` when given (``readable_ok``: also
        from a file its group or others can read), commands every tick (or every
        ``ecu_period_s`` [s] when that is shorter)."""
        secoc = SecOc(load_key(secoc_key, readable_ok)) if secoc_key is not None else None
        return cls(CommandLimits.from_parameters(plant_parameters), secoc,
                   drain_s=DEFAULT_DRAIN_SHARE * h, cycle_s=min(h, ecu_period_s or h))
