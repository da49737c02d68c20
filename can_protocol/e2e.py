"""End-to-end (E2E) protection: CRC-8 SAE J1850 and a 4-bit rolling counter.

The scheme follows AUTOSAR E2E profile 1 in spirit: every periodic frame carries a CRC-8
(SAE J1850: polynomial 0x1D, initial value 0xFF, final xor 0xFF, no reflection; check value
``crc8_j1850(b"123456789") == 0x4B``) and a counter that increases by one per frame, modulo 16.
The CRC covers the 11-bit message ID (low byte, then high byte) and every payload byte except
the CRC byte itself, so a frame received under a wrong ID fails the check too.

A receiver keeps one :class:`E2EChecker` per message and classifies each frame:

- ``OK``: CRC good, counter = previous + 1 (or the first frame seen);
- ``LOST``: CRC good, counter jumped by 2..15: ``delta - 1`` frames were lost before it;
  the data itself is fresh and usable;
- ``REPEATED``: CRC good, same counter as the previous frame (not usable);
- ``WRONG_CRC``: the CRC does not match (not usable; the counter state is left unchanged);
- ``STALE``: no usable frame for longer than the timeout; returned by :meth:`E2EChecker.poll`,
  which the caller evaluates with its own clock.

A gap of exactly 16 frames is indistinguishable from none with a 4-bit counter; the STALE
timeout covers long outages.
"""

from __future__ import annotations

import enum
from collections.abc import Iterable

__all__ = [
    "COUNTER_MODULO",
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
    WRONG_CRC = "WRONG_CRC"
    STALE = "STALE"
    UNKNOWN_ID = "UNKNOWN_ID"

    @property
    def usable(self) -> bool:
        """True when the frame carries fresh, intact data (OK or LOST)."""
        return self in (E2EStatus.OK, E2EStatus.LOST)


class E2EChecker:
    """Receiver state of one periodic message: counter sequence, freshness and error counts.

    Parameters
    ----------
    timeout:
        Seconds without a usable frame after which :meth:`poll` reports STALE.
    """

    def __init__(self, timeout: float = 0.02) -> None:
        self.timeout = float(timeout)
        self.last_counter: int | None = None
        self.last_valid_time: float | None = None
        self.lost_in_last = 0
        self.stale = False
        self.counts: dict[str, int] = {
            "rx": 0,
            "ok": 0,
            "lost_events": 0,
            "lost_frames": 0,
            "repeated": 0,
            "wrong_crc": 0,
            "stale": 0,
        }

    def check(self, counter: int, crc_ok: bool, now: float | None = None) -> E2EStatus:
        """Classify one received frame and update the counts.

        ``lost_in_last`` holds the number of frames lost before this one (LOST only).
        """
        c = self.counts
        c["rx"] += 1
        self.lost_in_last = 0
        if not crc_ok:
            c["wrong_crc"] += 1
            return E2EStatus.WRONG_CRC
        last = self.last_counter
        if last is None:
            status = E2EStatus.OK
        else:
            delta = (counter - last) % COUNTER_MODULO
            if delta == 1:
                status = E2EStatus.OK
            elif delta == 0:
                c["repeated"] += 1
                return E2EStatus.REPEATED
            else:
                status = E2EStatus.LOST
                self.lost_in_last = delta - 1
                c["lost_events"] += 1
                c["lost_frames"] += delta - 1
        if status is E2EStatus.OK:
            c["ok"] += 1
        self.last_counter = counter
        if now is not None:
            self.last_valid_time = now
        self.stale = False
        return status

    def poll(self, now: float) -> E2EStatus:
        """STALE if no usable frame arrived within ``timeout`` before ``now``, else OK.

        Each entry into STALE is counted once. Before any frame was seen, the timeout runs
        from the first call of :meth:`poll`.
        """
        if self.last_valid_time is None:
            self.last_valid_time = now
        if now - self.last_valid_time > self.timeout:
            if not self.stale:
                self.stale = True
                self.counts["stale"] += 1
            return E2EStatus.STALE
        return E2EStatus.OK

    def reset(self) -> None:
        """Forget the counter sequence (the next frame is accepted as a first frame)."""
        self.last_counter = None
