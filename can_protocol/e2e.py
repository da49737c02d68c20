"""End-to-end (E2E) protection: CRC-8 SAE J1850 and a 4-bit rolling counter.

The scheme follows AUTOSAR E2E profile 1 in spirit: every periodic frame carries a CRC-8
(SAE J1850: polynomial 0x1D, initial value 0xFF, final xor 0xFF, no reflection; check value
``crc8_j1850(b"123456789") == 0x4B``) and a counter that increases by one per frame, modulo 16.
The CRC covers the 11-bit message ID (low byte, then high byte) and every payload byte except
the CRC byte itself, so a frame received under a wrong ID fails the check too.

A receiver keeps one :class:`E2EChecker` per message and classifies each frame, in the spirit
of AUTOSAR's profile 1 with a configured maximum counter delta:

- ``OK``: CRC good, counter = previous + 1 (or the first frame seen);
- ``LOST``: CRC good, counter jumped by 2..``max_delta``: ``delta - 1`` frames were lost
  before it; the data itself is fresh and usable;
- ``WRONG_SEQUENCE``: CRC good, counter jumped by more than ``max_delta``: not usable. A
  sender that really restarted is taken back once ``resync_frames`` consecutive frames
  continue the new sequence with no usable frame of the old one between them (``RESYNC``),
  but never while the old sequence is alive (its last usable frame no older than
  ``timeout``): three frames in a row of a second sender are no restart of the first;
- ``REPEATED``: CRC good, same counter as the previous frame (not usable);
- ``WRONG_CRC``: the CRC does not match (not usable);
- ``WRONG_LENGTH``: the frame is not as long as the message (not usable);
- ``STALE``: no usable frame for longer than the timeout; returned by :meth:`E2EChecker.poll`,
  which the caller evaluates with its own clock.

Classifying does not move the sequence on: the receiver calls :meth:`E2EChecker.accept` for a
frame it really uses (it may still refuse a frame that passed E2E, e.g. an implausible value),
so a frame that fails any check leaves the state as it was. :meth:`E2EChecker.check` with
``commit=True`` does both at once (trace analysis).

A gap of exactly 16 frames is indistinguishable from none with a 4-bit counter; the STALE
timeout covers long outages.
"""

from __future__ import annotations

import enum
from collections.abc import Iterable

__all__ = [
    "COUNTER_MODULO",
    "DEFAULT_MAX_DELTA",
    "DEFAULT_RESYNC_FRAMES",
    "E2EChecker",
    "E2EStatus",
    "crc8_j1850",
    "e2e_crc",
    "next_counter",
]

COUNTER_MODULO = 16
_POLY = 0x1D


def _make_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ _POLY) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


_TABLE = _make_table()


def crc8_j1850(data: Iterable[int], init: int = 0xFF, xor_out: int = 0xFF) -> int:
    """CRC-8 SAE J1850 of ``data`` (bytes or an iterable of ints 0..255)."""
    crc = init
    table = _TABLE
    for byte in data:
        crc = table[crc ^ byte]
    return crc ^ xor_out


def e2e_crc(arbitration_id: int, payload: bytes | bytearray, crc_byte: int = 0) -> int:
    """CRC of one frame: over the ID (low byte, high byte) and the payload without its CRC byte."""
    table = _TABLE
    crc = table[0xFF ^ (arbitration_id & 0xFF)]
    crc = table[crc ^ ((arbitration_id >> 8) & 0xFF)]
    for i, byte in enumerate(payload):
        if i != crc_byte:
            crc = table[crc ^ byte]
    return crc ^ 0xFF


def next_counter(counter: int) -> int:
    """The rolling counter that follows ``counter``."""
    return (counter + 1) % COUNTER_MODULO


class E2EStatus(enum.StrEnum):
    """Receiver-side classification of a frame (or of a silence, for STALE)."""

    OK = "OK"
    REPEATED = "REPEATED"
    LOST = "LOST"
    WRONG_SEQUENCE = "WRONG_SEQUENCE"
    RESYNC = "RESYNC"
    WRONG_CRC = "WRONG_CRC"
    WRONG_LENGTH = "WRONG_LENGTH"
    STALE = "STALE"
    UNKNOWN_ID = "UNKNOWN_ID"

    @property
    def usable(self) -> bool:
        """True when the frame carries fresh, intact data (OK, LOST or RESYNC)."""
        return self in (E2EStatus.OK, E2EStatus.LOST, E2EStatus.RESYNC)


_COUNT_KEYS = {E2EStatus.REPEATED: "repeated", E2EStatus.WRONG_SEQUENCE: "wrong_sequence",
               E2EStatus.RESYNC: "resyncs"}

#: Default largest accepted counter step: up to two frames lost in a row are tolerated.
DEFAULT_MAX_DELTA = 3
#: Default number of consecutive frames of a new sequence that resynchronise a receiver.
DEFAULT_RESYNC_FRAMES = 3


class E2EChecker:
    """Receiver state of one periodic message: counter sequence, freshness and error counts.

    Parameters
    ----------
    timeout:
        Seconds without a usable frame after which :meth:`poll` reports STALE.
    max_delta:
        Largest counter step still accepted (1..15); 15 accepts any step (a permissive
        reader of recorded traces).
    resync_frames:
        Consecutive frames continuing a new sequence that make the receiver follow it.
    """

    def __init__(self, timeout: float = 0.02, max_delta: int = DEFAULT_MAX_DELTA,
                 resync_frames: int = DEFAULT_RESYNC_FRAMES) -> None:
        if not 1 <= max_delta < COUNTER_MODULO:
            raise ValueError(f"max_delta must be 1..{COUNTER_MODULO - 1}, got {max_delta}")
        if resync_frames < 1:
            raise ValueError(f"resync_frames must be >= 1, got {resync_frames}")
        self.timeout = float(timeout)
        self.max_delta = int(max_delta)
        self.resync_frames = int(resync_frames)
        self.last_counter: int | None = None
        self.last_valid_time: float | None = None
        self.lost_in_last = 0
        self.stale = False
        self._candidate: int | None = None  # last counter of a sequence not (yet) followed
        self._run = 0  # its length
        self.counts: dict[str, int] = {
            "rx": 0,
            "ok": 0,
            "lost_events": 0,
            "lost_frames": 0,
            "repeated": 0,
            "wrong_sequence": 0,
            "resyncs": 0,
            "wrong_crc": 0,
            "wrong_length": 0,
            "stale": 0,
        }

    def check(self, counter: int, crc_ok: bool, now: float | None = None,
              commit: bool = True) -> E2EStatus:
        """Classify one received frame and count the result; with ``commit`` a usable frame
        is also accepted (see :meth:`accept`).

        ``lost_in_last`` holds the number of frames lost before this one (LOST only).
        """
        c = self.counts
        c["rx"] += 1
        self.lost_in_last = 0
        if not crc_ok:
            c["wrong_crc"] += 1
            return E2EStatus.WRONG_CRC
        status = self._classify(counter, now)
        if status is E2EStatus.OK:
            c["ok"] += 1
        elif status is E2EStatus.LOST:
            c["lost_events"] += 1
            c["lost_frames"] += self.lost_in_last
        else:
            c[_COUNT_KEYS[status]] += 1
        if commit and status.usable:
            self.accept(counter, now)
        return status

    def wrong_length(self) -> E2EStatus:
        """Count a frame of the wrong length (its fields cannot be read): WRONG_LENGTH."""
        self.counts["rx"] += 1
        self.counts["wrong_length"] += 1
        self.lost_in_last = 0
        return E2EStatus.WRONG_LENGTH

    def _classify(self, counter: int, now: float | None = None) -> E2EStatus:
        last = self.last_counter
        if last is None:
            return E2EStatus.OK
        delta = (counter - last) % COUNTER_MODULO
        if delta == 1:
            return E2EStatus.OK
        if delta == 0:
            return E2EStatus.REPEATED
        if delta <= self.max_delta:
            self.lost_in_last = delta - 1
            return E2EStatus.LOST
        follows = self._candidate is not None and counter == next_counter(self._candidate)
        self._run = self._run + 1 if follows else 1
        self._candidate = counter
        if self._run >= self.resync_frames and not self.alive(now):
            return E2EStatus.RESYNC
        return E2EStatus.WRONG_SEQUENCE

    def alive(self, now: float | None) -> bool:
        """True when the accepted sequence's last usable frame is no older than ``timeout`` at
        ``now`` [s] (False when either time is unknown): its sender is still there."""
        last = self.last_valid_time
        return now is not None and last is not None and now - last <= self.timeout

    def accept(self, counter: int, now: float | None = None) -> None:
        """The receiver uses this frame: the sequence continues from ``counter``."""
        self.last_counter = counter
        self._candidate, self._run = None, 0
        if now is not None:
            self.last_valid_time = now
        self.stale = False

    def heard(self, at: float) -> None:
        """A usable frame of this message came at ``at`` [s], read later than it came: the
        timeout runs from its arrival (never back in time), as if a receive interrupt had
        seen it."""
        if self.last_valid_time is None or at > self.last_valid_time:
            self.last_valid_time = at
            self.stale = False

    def not_run(self, seconds: float) -> None:
        """The receiver itself did not run for ``seconds`` [s] (its task held up): the
        timeout does not count them, as a reception timeout counted in the receiving task's
        own cycles (AUTOSAR COM's, in ``Com_MainFunctionRx``) would not."""
        if self.last_valid_time is not None and seconds > 0:
            self.last_valid_time += seconds

    def overdue(self, now: float) -> bool:
        """True when the last usable frame is older than ``timeout`` at ``now`` [s] (False
        before any); unlike :meth:`poll`, counts nothing."""
        return self.last_valid_time is not None and now - self.last_valid_time > self.timeout

    def poll(self, now: float) -> E2EStatus:
        """STALE if no usable frame arrived within ``timeout`` before ``now``, else OK.

        Each entry into STALE is counted once. Before any frame was seen, the timeout runs
        from the first call of :meth:`poll`.
        """
        if self.last_valid_time is None:
            self.last_valid_time = now
        if self.overdue(now):
            if not self.stale:
                self.stale = True
                self.counts["stale"] += 1
            return E2EStatus.STALE
        return E2EStatus.OK

    def reset(self) -> None:
        """Forget the counter sequence (the next frame is accepted as a first frame)."""
        self.last_counter = None
        self._candidate, self._run = None, 0
