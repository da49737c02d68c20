"""Authenticated frames after AUTOSAR SecOC: AES-128 CMAC, truncated MAC and freshness in CAN FD.

A secured frame is a CAN FD frame of 20 bytes (bit rate switch on) on the message's own ID::

    bytes  0..7   the authentic frame: the DBC message's 8 bytes, E2E CRC and counter inside
    bytes  8..11  truncated freshness value: the low 32 bits of the 64-bit FV, little-endian
    bytes 12..19  truncated MAC: the first 64 bits of
                  AES-128-CMAC(key, ID as 2 bytes big-endian || bytes 0..7 || FV as 8 bytes
                  big-endian)

Freshness value (FV), one per data ID: the sender takes ``max(previous FV + 1, its wall clock
in microseconds since the Unix epoch)``, so the FV rises strictly, also across a restart of the
sender. The receiver rebuilds the full FV as the value with the received low 32 bits nearest
its own clock, and accepts a frame only when the MAC verifies over that FV, the FV is above the
last one it accepted on that ID (a replay is never newer) and within ``window_s`` of its own
clock (a frame recorded earlier and played to a receiver that has just started is too old).
Both nodes need the same key and clocks that agree within the window (one machine, or NTP/PTP).

:func:`secured_database` gives the FD messages as a cantools database (the DBC's messages with
two more signals), for tools that decode a trace of secured frames.
"""

from __future__ import annotations

import argparse
import copy
import enum
import hmac
import time
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import can
import cantools
from cryptography.hazmat.primitives import cmac
from cryptography.hazmat.primitives.ciphers import algorithms

from can_protocol.errors import CanProtocolError

__all__ = [
    "AUTHENTIC_LENGTH",
    "FV_BYTES",
    "MAC_BYTES",
    "READABLE_KEY_OPTION",
    "SECURED_LENGTH",
    "SecOc",
    "SecOcKeyError",
    "SecOcStatus",
    "Verified",
    "add_readable_key_option",
    "key_of_options",
    "load_key",
    "parse_key",
    "secured_database",
]

KEY_BYTES = 16  # AES-128
AUTHENTIC_LENGTH = 8
FV_BYTES = 4
MAC_BYTES = 8
SECURED_LENGTH = AUTHENTIC_LENGTH + FV_BYTES + MAC_BYTES  # a valid CAN FD length (DLC 11)
DEFAULT_WINDOW_S = 1.0
_FV_MOD = 1 << (8 * FV_BYTES)


class SecOcKeyError(CanProtocolError):
    """A key file is missing or does not hold 32 hex digits."""


def parse_key(text: str, where: str = "the key") -> bytes:
    """The 128-bit key written as 32 hex digits on one line (white space around is allowed)."""
    lines = [line.strip() for line in text.strip().splitlines()]
    digits = lines[0] if len(lines) == 1 else ""
    try:
        key = bytes.fromhex(digits)
    except ValueError:
        key = b""
    if len(key) != KEY_BYTES or len(digits) != 2 * KEY_BYTES:
        raise SecOcKeyError(f"{where} must hold a 128-bit key as 32 hex digits on one line "
                            "(e.g. made with `python -c \"import secrets; "
                            "print(secrets.token_hex(16))\"`)")
    return key


#: The option of every command that loads a key (hil-run, ecu-run, can-trace) to accept a
#: key file that group or others may open.
READABLE_KEY_OPTION = "--secoc-readable-key-ok"
#: The permission bits that open a file to its group or to others.
_OPEN_BITS = 0o077


def load_key(path: str | Path, readable_ok: bool = False) -> bytes:
    """Read a key file (see :func:`parse_key`); one-line :class:`SecOcKeyError` otherwise.

    As ssh refuses a private key that others can read, a key file whose permissions let its
    group or others at it (any of the bits 0o077) is refused before it is read, unless
    ``readable_ok`` (:data:`READABLE_KEY_OPTION`). No message ever holds the key.
    """
    p = Path(path)
    try:
        mode = p.stat().st_mode & 0o7777
        if mode & _OPEN_BITS and not readable_ok:
            raise SecOcKeyError(f"the SecOC key file '{p}' is open to its group or others "
                                f"(mode {mode:04o}); make it private (chmod 600 '{p}') or "
                                f"accept it with {READABLE_KEY_OPTION}")
        text = p.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        why = getattr(exc, "strerror", None) or type(exc).__name__
        raise SecOcKeyError(f"cannot read the SecOC key file '{p}': {why}") from None
    return parse_key(text, f"the SecOC key file '{p}'")


def add_readable_key_option(parser: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """Add :data:`READABLE_KEY_OPTION` (dest ``secoc_readable_key_ok``) to a command that
    loads a ``--secoc`` key file."""
    parser.add_argument(READABLE_KEY_OPTION, dest="secoc_readable_key_ok", action="store_true",
                        help="accept a --secoc key file that its group or others can read "
                             "(refused otherwise, as ssh refuses such a private key)")


def key_of_options(path: str | Path | None, readable_ok: bool) -> bytes | None:
    """The key of ``--secoc PATH`` (None without one); :data:`READABLE_KEY_OPTION` without a
    key file is refused in one line."""
    if path is None:
        if readable_ok:
            raise SecOcKeyError(f"{READABLE_KEY_OPTION} applies to a --secoc key file; give "
                                "--secoc KEYFILE or drop it")
        return None
    return load_key(path, readable_ok)


class SecOcStatus(enum.StrEnum):
    """What the receiver made of one frame."""

    AUTHENTIC = "authentic"
    NOT_SECURED = "not_secured"  # a classic frame, or not 20 bytes: nothing to verify
    BAD_MAC = "bad_mac"  # the MAC does not verify: not sent by a key holder
    REPLAYED = "replayed"  # authentic MAC, but the FV is not above the last accepted one
    UNTIMELY = "untimely"  # authentic MAC, but the FV is farther than the window from now


class Verified(NamedTuple):
    """A verified frame: its status, the authentic classic frame (AUTHENTIC only), its FV."""

    status: SecOcStatus
    authentic: can.Message | None
    fv: int = -1


def _wall_us() -> int:
    return time.time_ns() // 1000


class SecOc:
    """Secure outgoing frames and verify incoming ones, with one 128-bit key.

    ``clock_us`` gives the wall clock [us since the epoch]; ``window_s`` [s] is how far a
    received FV may be from it.
    """

    def __init__(self, key: bytes, window_s: float = DEFAULT_WINDOW_S,
                 clock_us: Callable[[], int] = _wall_us) -> None:
        if len(key) != KEY_BYTES:
            raise SecOcKeyError(f"a SecOC key has {KEY_BYTES} bytes, got {len(key)}")
        self._cmac = cmac.CMAC(algorithms.AES(key))
        self.window_us = int(window_s * 1e6)
        self.clock_us = clock_us
        self._tx_fv: dict[int, int] = {}
        self._rx_fv: dict[int, int] = {}
        self.counts = dict.fromkeys(("secured", *(s.value for s in SecOcStatus)), 0)

    def mac(self, can_id: int, payload: bytes, fv: int) -> bytes:
        """The truncated MAC of one authentic payload under a full freshness value."""
        c = self._cmac.copy()
        c.update(can_id.to_bytes(2, "big") + bytes(payload) + fv.to_bytes(8, "big"))
        return c.finalize()[:MAC_BYTES]

    def secure(self, msg: can.Message) -> can.Message:
        """The secured CAN FD frame of an 8-byte frame (the next FV of its ID); with bit rate
        switch unless ``msg`` is a CAN FD frame without it."""
        can_id = msg.arbitration_id
        fv = max(self._tx_fv.get(can_id, -1) + 1, self.clock_us())
        self._tx_fv[can_id] = fv
        payload = bytes(msg.data)
        data = payload + (fv % _FV_MOD).to_bytes(FV_BYTES, "little") + self.mac(can_id, payload,
                                                                                 fv)
        self.counts["secured"] += 1
        return can.Message(timestamp=msg.timestamp, arbitration_id=can_id,
                           is_extended_id=msg.is_extended_id, data=data, is_fd=True,
                           bitrate_switch=msg.bitrate_switch or not msg.is_fd, check=False)

    def _full_fv(self, truncated: int, now_us: int) -> int:
        """The FV with these low bits nearest ``now_us``."""
        base = now_us - now_us % _FV_MOD + truncated
        return min((base - _FV_MOD, base, base + _FV_MOD), key=lambda v: abs(v - now_us))

    def verify(self, msg: can.Message) -> Verified:
        """Check one received frame; an authentic one moves its ID's freshness on."""
        data = bytes(msg.data)
        if not msg.is_fd or len(data) != SECURED_LENGTH:
            return self._count(Verified(SecOcStatus.NOT_SECURED, None))
        payload = data[:AUTHENTIC_LENGTH]
        now = self.clock_us()
        truncated = int.from_bytes(data[AUTHENTIC_LENGTH:AUTHENTIC_LENGTH + FV_BYTES], "little")
        fv = self._full_fv(truncated, now)
        can_id = msg.arbitration_id
        if not hmac.compare_digest(self.mac(can_id, payload, fv), data[-MAC_BYTES:]):
            return self._count(Verified(SecOcStatus.BAD_MAC, None, fv))
        if fv <= self._rx_fv.get(can_id, -1):
            return self._count(Verified(SecOcStatus.REPLAYED, None, fv))
        if abs(fv - now) > self.window_us:
            return self._count(Verified(SecOcStatus.UNTIMELY, None, fv))
        self._rx_fv[can_id] = fv
        authentic = can.Message(timestamp=msg.timestamp, arbitration_id=can_id,
                                is_extended_id=msg.is_extended_id, data=payload, check=False)
        return self._count(Verified(SecOcStatus.AUTHENTIC, authentic, fv))

    def _count(self, verified: Verified) -> Verified:
        self.counts[verified.status.value] += 1
        return verified


def secured_database(db: cantools.database.can.Database) -> cantools.database.can.Database:
    """The secured CAN FD frames of ``db``'s messages: same IDs and signals, 20 bytes, plus
    ``secoc_fv`` (bits 64..95) and ``secoc_mac`` (bits 96..159, the MAC bytes read as one
    little-endian integer)."""
    Signal, Message = cantools.database.can.Signal, cantools.database.can.Message
    extra = (("secoc_fv", 8 * AUTHENTIC_LENGTH, 8 * FV_BYTES,
              "Freshness value, low 32 bits (SecOC)."),
             ("secoc_mac", 8 * (AUTHENTIC_LENGTH + FV_BYTES), 8 * MAC_BYTES,
              "AES-128-CMAC truncated to 64 bits (SecOC)."))
    messages = []
    for m in db.messages:
        signals = [copy.deepcopy(s) for s in m.signals]
        signals += [Signal(name, start=start, length=length, byte_order="little_endian",
                           is_signed=False, comment=comment)
                    for name, start, length, comment in extra]
        messages.append(Message(frame_id=m.frame_id, name=m.name, length=SECURED_LENGTH,
                                signals=signals, is_fd=True, senders=m.senders,
                                comment=m.comment, cycle_time=m.cycle_time,
                                is_extended_frame=m.is_extended_frame,
                                dbc_specifics=copy.deepcopy(m.dbc)))
    specifics = copy.deepcopy(db.dbc)
    if specifics is not None and "BusType" in specifics.attributes:
        specifics.attributes["BusType"].value = "CAN FD"
    return cantools.database.can.Database(messages=messages, nodes=db.nodes, buses=db.buses,
                                          version=db.version, dbc_specifics=specifics)
