"""Frame codec: physical values <-> E2E-protected ``can.Message`` objects.

The DBC (``suspension.dbc``) is the single source of truth. At load time each message's
layout is read from the cantools database and compiled into shift/mask/scale tuples, so that
encoding and decoding one frame costs a few microseconds (it sits in a 1 kHz loop) instead of
going through cantools' generic path; a test checks that both agree bit for bit.

Every message carries two protocol signals, ``crc`` (a whole byte) and ``counter`` (4 bits),
filled by :meth:`FrameCodec.encode` and checked by :meth:`FrameCodec.decode`.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, NamedTuple

import can
import cantools

from can_protocol.e2e import COUNTER_MODULO, DEFAULT_MAX_DELTA, E2EChecker, E2EStatus, e2e_crc
from can_protocol.errors import DatabaseLayoutError, SignalRangeError, UnknownMessageError

__all__ = [
    "CRC_SIGNAL",
    "FrameFormat",
    "COUNTER_SIGNAL",
    "Decoded",
    "FrameCodec",
    "MessageLayout",
    "SignalLayout",
    "database_path",
    "load_database",
]

CRC_SIGNAL = "crc"
COUNTER_SIGNAL = "counter"
_DEFAULT_MIN_TIMEOUT = 0.02  # s
_TIMEOUT_CYCLES = 3


def database_path() -> Path:
    """Path of the shipped DBC file."""
    return Path(str(resources.files("can_protocol").joinpath("suspension.dbc")))


@functools.lru_cache(maxsize=8)
def _parsed_dbc(path: str, size: int, mtime_ns: int) -> cantools.database.can.Database:  # noqa: ARG001
    return cantools.database.load_file(path, strict=True)


def load_database(path: str | Path | None = None) -> cantools.database.can.Database:
    """Load the shipped DBC (or the one at ``path``) with cantools, strict checks on.

    A file that is missing or does not parse raises :class:`DatabaseLayoutError` naming it.
    Parsed once per version of the file (its path, size and modification time); the
    database is shared: read it, do not change it.
    """
    where = Path(path or database_path())
    try:
        stat = where.stat()
        return _parsed_dbc(str(where.resolve()), stat.st_size, stat.st_mtime_ns)
    except OSError as exc:
        raise DatabaseLayoutError(f"cannot read DBC file '{where}': {exc.strerror}") from None
    except Exception as exc:  # cantools raises several parser error types
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise DatabaseLayoutError(f"DBC file '{where}' does not parse ({first}); give a valid "
                                  "DBC, e.g. the shipped can_protocol/suspension.dbc") from None


@dataclass(frozen=True)
class SignalLayout:
    """One application signal, compiled: ``raw = (payload_int >> start) & mask``."""

    name: str
    start: int
    length: int
    signed: bool
    scale: float
    offset: float
    minimum: float
    maximum: float
    raw_min: int
    raw_max: int
    unit: str
    integer: bool  # scale 1 and offset 0: decoded as int


@dataclass(frozen=True)
class MessageLayout:
    """One message, compiled from the DBC."""

    name: str
    frame_id: int
    length: int
    is_extended: bool
    cycle_time: float | None  # s, from GenMsgCycleTime
    crc_byte: int
    counter_start: int
    signals: tuple[SignalLayout, ...]

    @property
    def signal_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.signals)


class Decoded(NamedTuple):
    """One received frame: message name (None for an unknown ID), values, E2E status."""

    name: str | None
    values: dict[str, float | int]
    status: E2EStatus
    counter: int = -1
    lost: int = 0  # frames lost before this one (status LOST)
    timestamp: float = 0.0
    crc: int = -1  # the frame's CRC byte (what an answer echoes)


def _physical(layout: MessageLayout, word: int) -> dict[str, float | int]:
    """The application signals' physical values of a payload read as one integer."""
    out: dict[str, float | int] = {}
    for sig in layout.signals:
        raw = (word >> sig.start) & ((1 << sig.length) - 1)
        if sig.signed and raw >> (sig.length - 1):
            raw -= 1 << sig.length
        out[sig.name] = _scaled(sig, raw)
    return out


def _scaled(sig: SignalLayout, raw: int) -> float | int:
    """The physical value of a signal's raw integer (an int for an integer signal)."""
    return raw if sig.integer else raw * sig.scale + sig.offset


def _compile_signal(message: Any, signal: Any) -> SignalLayout:
    where = f"{message.name}.{signal.name}"
    if signal.byte_order != "little_endian":
        raise DatabaseLayoutError(f"{where}: only Intel (little-endian) signals are supported")
    if signal.is_float or signal.is_multiplexer or signal.multiplexer_ids:
        raise DatabaseLayoutError(f"{where}: float and multiplexed signals are not supported")
    if signal.start + signal.length > 8 * message.length:
        raise DatabaseLayoutError(f"{where}: signal does not fit the {message.length}-byte frame")
    n = signal.length
    lo, hi = (-(1 << (n - 1)), (1 << (n - 1)) - 1) if signal.is_signed else (0, (1 << n) - 1)
    scale, offset = float(signal.scale), float(signal.offset)
    minimum = signal.minimum if signal.minimum is not None else lo * scale + offset
    maximum = signal.maximum if signal.maximum is not None else hi * scale + offset
    raw_a, raw_b = round((minimum - offset) / scale), round((maximum - offset) / scale)
    raw_min, raw_max = max(lo, min(raw_a, raw_b)), min(hi, max(raw_a, raw_b))
    return SignalLayout(
        name=signal.name,
        start=signal.start,
        length=n,
        signed=bool(signal.is_signed),
        scale=scale,
        offset=offset,
        minimum=float(minimum),
        maximum=float(maximum),
        raw_min=raw_min,
        raw_max=raw_max,
        unit=signal.unit or "",
        integer=signal.scale == 1 and signal.offset == 0,
    )


def _compile_message(message: Any) -> MessageLayout:
    by_name = {s.name: s for s in message.signals}
    crc, counter = by_name.get(CRC_SIGNAL), by_name.get(COUNTER_SIGNAL)
    if crc is None or counter is None:
        raise DatabaseLayoutError(f"{message.name}: needs the signals 'crc' and 'counter'")
    if crc.length != 8 or crc.start % 8 or crc.byte_order != "little_endian":
        raise DatabaseLayoutError(f"{message.name}.crc must be one whole byte")
    if counter.length != 4 or counter.byte_order != "little_endian":
        raise DatabaseLayoutError(f"{message.name}.counter must be a 4-bit Intel signal")
    signals = tuple(
        _compile_signal(message, s)
        for s in message.signals
        if s.name not in (CRC_SIGNAL, COUNTER_SIGNAL)
    )
    cycle = message.cycle_time
    return MessageLayout(
        name=message.name,
        frame_id=message.frame_id,
        length=message.length,
        is_extended=bool(message.is_extended_frame),
        cycle_time=cycle / 1000.0 if cycle else None,
        crc_byte=crc.start // 8,
        counter_start=counter.start,
        signals=signals,
    )


class FrameFormat(NamedTuple):
    """How a node's frames go on the wire: CAN FD or classic, with bit rate switch or not."""

    fd: bool = False
    bitrate_switch: bool = False


CLASSIC = FrameFormat()


class FrameCodec:
    """Encode and decode the frames of one DBC, with E2E counters and per-message counts.

    Parameters
    ----------
    db:
        A cantools database; the shipped DBC when None.
    timeouts:
        STALE timeout [s] per message name; default ``max(0.02, 3 * cycle time)``.
    max_delta:
        Largest counter step the E2E checkers accept (15: any, for reading traces).
    frame_format:
        The frames :meth:`encode` makes: classic (the default) or CAN FD (python-can's
        ``--fd``), with bit rate switch or not.
    """

    def __init__(
        self,
        db: cantools.database.can.Database | None = None,
        timeouts: dict[str, float] | None = None,
        max_delta: int = DEFAULT_MAX_DELTA,
        frame_format: FrameFormat = CLASSIC,
    ) -> None:
        self.db = db if db is not None else load_database()
        self.frame_format = frame_format
        self.layouts: dict[str, MessageLayout] = {}
        self._by_id: dict[tuple[int, bool], MessageLayout] = {}
        for message in self.db.messages:
            layout = _compile_message(message)
            self.layouts[layout.name] = layout
            self._by_id[(layout.frame_id, layout.is_extended)] = layout
        timeouts = timeouts or {}
        self.checkers: dict[str, E2EChecker] = {}
        for name, layout in self.layouts.items():
            default = max(_DEFAULT_MIN_TIMEOUT, _TIMEOUT_CYCLES * (layout.cycle_time or 0.0))
            self.checkers[name] = E2EChecker(timeouts.get(name, default), max_delta)
        self._tx_counter = dict.fromkeys(self.layouts, 0)
        self._tx_count = dict.fromkeys(self.layouts, 0)
        self._unknown = 0
        #: ``"Message.signal" -> n``: values saturated to the signal's range (strict=False)
        self.saturated: dict[str, int] = {}
        self._accept_hooks: list[Callable[[Decoded], None]] = []

    # ----------------------------------------------------------------- look-ups
    def layout(self, name: str) -> MessageLayout:
        """Compiled layout of message ``name``."""
        try:
            return self.layouts[name]
        except KeyError:
            raise UnknownMessageError(f"no message named {name!r} in the DBC") from None

    def frame_id(self, name: str) -> int:
        """Arbitration ID of message ``name``."""
        return self.layout(name).frame_id

    def name_of(self, arbitration_id: int, is_extended: bool = False) -> str | None:
        """Message name of an ID, None when the DBC does not define it."""
        layout = self._by_id.get((arbitration_id, is_extended))
        return layout.name if layout else None

    def crc_of(self, msg: can.Message) -> int:
        """The E2E CRC byte carried by ``msg`` (one of the DBC's messages)."""
        layout = self._by_id.get((msg.arbitration_id, msg.is_extended_id))
        if layout is None:
            raise UnknownMessageError(f"ID 0x{msg.arbitration_id:X} is not in the DBC")
        return msg.data[layout.crc_byte]

    def counter_of(self, msg: can.Message) -> int:
        """The E2E counter carried by ``msg`` (one of the DBC's messages)."""
        layout = self._by_id.get((msg.arbitration_id, msg.is_extended_id))
        if layout is None:
            raise UnknownMessageError(f"ID 0x{msg.arbitration_id:X} is not in the DBC")
        return (int.from_bytes(msg.data, "little") >> layout.counter_start) & (COUNTER_MODULO - 1)

    # ------------------------------------------------------------------ encode
    def encode_payload(
        self, name: str, values: dict[str, float], counter: int, *, strict: bool = True
    ) -> bytes:
        """Payload bytes of one frame with the given counter (CRC filled in).

        With ``strict`` (default) a value outside its declared range raises
        :class:`SignalRangeError`; otherwise it saturates at the range limit and is counted
        in :attr:`saturated`.
        """
        layout = self.layouts.get(name)
        if layout is None:
            raise UnknownMessageError(f"no message named {name!r} in the DBC")
        word = (counter % COUNTER_MODULO) << layout.counter_start
        for sig in layout.signals:
            try:
                value = values[sig.name]
            except KeyError:
                raise SignalRangeError(name, sig.name, "<missing>") from None
            raw = self._raw(name, sig, value, strict)
            word |= (raw & ((1 << sig.length) - 1)) << sig.start
        payload = bytearray(word.to_bytes(layout.length, "little"))
        payload[layout.crc_byte] = e2e_crc(layout.frame_id, payload, layout.crc_byte)
        return bytes(payload)

    def _raw(self, name: str, sig: SignalLayout, value: Any, strict: bool) -> int:
        """The raw integer of ``value`` in signal ``sig`` of message ``name``: rounded to the
        signal's step; beyond its range it raises (``strict``) or saturates and is counted."""
        try:
            raw = round((value - sig.offset) / sig.scale)
        except (TypeError, ValueError, OverflowError):
            if not strict and isinstance(value, float) and not math.isnan(value):
                self._count_saturated(name, sig.name)
                return sig.raw_max if value > 0 else sig.raw_min
            raise SignalRangeError(name, sig.name, value) from None
        if raw < sig.raw_min or raw > sig.raw_max:
            if strict:
                raise SignalRangeError(name, sig.name, value, sig.minimum, sig.maximum)
            self._count_saturated(name, sig.name)
            return sig.raw_min if raw < sig.raw_min else sig.raw_max
        return raw

    def quantize(self, name: str, values: Mapping[str, float], *, strict: bool = True,
                 fill: float | None = None, signals: Collection[str] | None = None
                 ) -> dict[str, float | int]:
        """``values`` as the receiver of frame ``name`` reads them, without a payload: each
        signal rounded to its step and saturated (unless ``strict``) as
        :meth:`encode_payload` does, then scaled back as :meth:`decode_payload` does (the
        same numbers and the same :attr:`saturated` counts). ``fill``: the value of a
        signal absent from ``values`` (None: an absent signal raises); ``signals``: only
        these of the frame's signals (None: all)."""
        layout = self.layout(name)
        out: dict[str, float | int] = {}
        for sig in layout.signals:
            if signals is not None and sig.name not in signals:
                continue
            try:
                value = values[sig.name]
            except KeyError:
                if fill is None:
                    raise SignalRangeError(name, sig.name, "<missing>") from None
                value = fill
            out[sig.name] = _scaled(sig, self._raw(name, sig, value, strict))
        return out

    def _count_saturated(self, message: str, signal: str) -> None:
        key = f"{message}.{signal}"
        self.saturated[key] = self.saturated.get(key, 0) + 1

    def encode(
        self,
        name: str,
        values: dict[str, float],
        *,
        counter: int | None = None,
        strict: bool = True,
        timestamp: float = 0.0,
    ) -> can.Message:
        """A ``can.Message`` for ``name``; the message's rolling counter advances by one.

        ``counter`` overrides the rolling counter for this frame (the sequence then continues
        from it), e.g. to send a deliberate repeat in a test.
        """
        layout = self.layouts.get(name)
        if layout is None:
            raise UnknownMessageError(f"no message named {name!r} in the DBC")
        ctr = self._tx_counter[name] if counter is None else counter % COUNTER_MODULO
        payload = self.encode_payload(name, values, ctr, strict=strict)
        self._tx_counter[name] = (ctr + 1) % COUNTER_MODULO
        self._tx_count[name] += 1
        return can.Message(
            timestamp=timestamp,
            arbitration_id=layout.frame_id,
            is_extended_id=layout.is_extended,
            data=payload,
            is_fd=self.frame_format.fd,
            bitrate_switch=self.frame_format.bitrate_switch,
            check=False,
        )

    # ------------------------------------------------------------------ decode
    def decode_payload(self, name: str, data: bytes | bytearray) -> dict[str, float | int]:
        """Physical values of a payload (no E2E check, no counts)."""
        return _physical(self.layout(name), int.from_bytes(data, "little"))

    def decode(self, msg: can.Message, now: float | None = None, commit: bool = True) -> Decoded:
        """Decode ``msg``, check its length, CRC and counter, and count the result.

        ``now`` [s] is the receive time used for STALE supervision (default: the message's
        timestamp). With ``commit`` a usable frame moves its message's counter sequence on;
        without, the caller does so with :meth:`accept` once it has decided to use the frame.
        A frame of wrong length is WRONG_LENGTH (no values); an ID absent from the DBC gives
        ``Decoded(None, {}, UNKNOWN_ID)``.
        """
        layout = self._by_id.get((msg.arbitration_id, msg.is_extended_id))
        t = msg.timestamp if now is None else now
        if layout is None:
            self._unknown += 1
            return Decoded(None, {}, E2EStatus.UNKNOWN_ID, -1, 0, t)
        checker = self.checkers[layout.name]
        data = msg.data
        if len(data) != layout.length:
            return Decoded(layout.name, {}, checker.wrong_length(), -1, 0, t)
        word = int.from_bytes(data, "little")
        counter = (word >> layout.counter_start) & 0xF
        crc_ok = data[layout.crc_byte] == e2e_crc(layout.frame_id, data, layout.crc_byte)
        status = checker.check(counter, crc_ok, t, commit)
        return Decoded(layout.name, _physical(layout, word), status, counter,
                       checker.lost_in_last, t, data[layout.crc_byte])

    def on_accept(self, hook: Callable[[Decoded], None]) -> None:
        """Call ``hook(decoded)`` for every frame :meth:`accept` or :meth:`keep_in_sequence`
        moves a sequence on with (a watch that must know which frame the sequence holds)."""
        self._accept_hooks.append(hook)

    def accept(self, decoded: Decoded) -> None:
        """Use a frame decoded with ``commit=False``: its message's sequence moves on."""
        if decoded.name is not None and decoded.status.usable:
            self.checkers[decoded.name].accept(decoded.counter, decoded.timestamp)
            for hook in self._accept_hooks:
                hook(decoded)

    def keep_in_sequence(self, decoded: Decoded, arrived: float | None = None) -> None:
        """A frame decoded with ``commit=False`` that is in sequence but that the receiver
        will not use (it came too late for that): the sequence moves on. Without it a 4-bit
        counter reads 15 such frames in a row as a repeat. The timeout does not start again,
        unless ``arrived`` [s, the receiver's clock] says when the frame came: the stream was
        alive then (:meth:`E2EChecker.heard`)."""
        if decoded.name is not None and decoded.status.usable:
            checker = self.checkers[decoded.name]
            checker.accept(decoded.counter)
            if arrived is not None:
                checker.heard(arrived)
            for hook in self._accept_hooks:
                hook(decoded)

    # ------------------------------------------------------------ supervision
    def poll(self, name: str, now: float) -> E2EStatus:
        """STALE when no usable ``name`` frame arrived within its timeout, else OK."""
        try:
            return self.checkers[name].poll(now)
        except KeyError:
            raise UnknownMessageError(f"no message named {name!r} in the DBC") from None

    @property
    def counters(self) -> dict[str, dict[str, int]]:
        """Per-message counts (JSON-ready): tx, rx, ok, lost_events, lost_frames,
        repeated, wrong_sequence, resyncs, wrong_crc, wrong_length, stale; plus
        ``"unknown_id": {"rx": n}``."""
        out: dict[str, dict[str, int]] = {}
        for name in self.layouts:
            entry = {"tx": self._tx_count[name]}
            entry.update(self.checkers[name].counts)
            out[name] = entry
        out["unknown_id"] = {"rx": self._unknown}
        return out

    def e2e_errors(self, name: str | None = None) -> int:
        """Frames E2E refused plus frames lost before usable ones: wrong_crc + wrong_length
        + repeated + wrong_sequence + lost_frames (one message, or all)."""
        names = [name] if name else list(self.layouts)
        keys = ("wrong_crc", "wrong_length", "repeated", "wrong_sequence", "lost_frames")
        return sum(self.checkers[n].counts[k] for n in names for k in keys)
