"""Bus load of classic CAN traffic at a declared bitrate, with worst-case bit stuffing.

A classic data frame with ``s`` data bytes has ``g + 8 s + 13`` bits on the wire, where
``g = 34`` (11-bit ID) or ``54`` (29-bit ID) bits are subject to stuffing (SOF, arbitration,
control, data, CRC) and 13 are not (CRC delimiter, ACK slot and delimiter, 7-bit EOF, 3-bit
intermission). Stuffing adds at most ``floor((g + 8 s - 1) / 4)`` bits. For an 8-byte
standard frame: 47 + 64 = 111 bits plus 24 stuff bits = 135 bits (the worst case published by
Davis, Burns, Bril and Lukkien, "Controller Area Network (CAN) schedulability analysis:
refuted, revisited and revised", Real-Time Systems 35, 2007).

A CAN FD frame with bit rate switch (ISO 11898-1:2015 frame format) spends part of its bits
at the nominal rate and part at the data rate. Nominal: SOF, 11-bit ID, RRS, IDE, FDF, res,
BRS (17 bits, 36 with a 29-bit ID) with worst-case dynamic stuffing ``floor((17 - 1) / 4)``,
then CRC delimiter, ACK slot and delimiter, EOF and intermission (13 bits). Data rate: ESI,
DLC and the data (``5 + 8 s`` bits) with worst-case dynamic stuffing ``floor((5 + 8 s) / 4)``,
the stuff count (4 bits), the CRC (17 bits up to 16 data bytes, 21 above) and the fixed stuff
bits of those fields (one before the stuff count and one after every fourth bit:
``1 + floor((4 + crc - 1) / 4)``). A 20-byte frame: 34 nominal + 238 data bits.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from dataclasses import dataclass, field

from can_protocol.codec import load_database
from can_protocol.errors import BusOverloadError
from can_protocol.secoc import SECURED_LENGTH

__all__ = [
    "DEFAULT_BITRATE",
    "ERROR_LOAD",
    "FD_DATA_BITRATE",
    "WARN_LOAD",
    "BusLoad",
    "BusLoadWarning",
    "bus_load",
    "check_bus_load",
    "fd_frame_bits",
    "frame_bits",
    "loop_bus_load",
]

FD_DATA_BITRATE = 2_000_000  # bit/s, a common CAN FD data phase
FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)

DEFAULT_BITRATE = 500_000  # bit/s
WARN_LOAD = 0.80
ERROR_LOAD = 1.00
STATUS_RATE = 10.0  # Hz, EcuStatus and BenchStatus


class BusLoadWarning(UserWarning):
    """The declared traffic loads the bus beyond 80 %."""


def frame_bits(dlc: int, *, extended: bool = False, stuffing: bool = True) -> int:
    """Bits on the wire of one classic CAN data frame (worst-case stuffing by default),
    including the 3-bit intermission."""
    if not 0 <= dlc <= 8:
        raise ValueError(f"classic CAN DLC must be 0..8, got {dlc}")
    g = 54 if extended else 34
    bits = g + 8 * dlc + 13
    if stuffing:
        bits += (g + 8 * dlc - 1) // 4
    return bits


def fd_frame_bits(length: int, *, extended: bool = False) -> tuple[int, int]:
    """(nominal-rate bits, data-rate bits) on the wire of one CAN FD data frame of ``length``
    bytes with bit rate switch, worst-case stuffing, intermission included."""
    if length not in FD_LENGTHS:
        raise ValueError(f"a CAN FD frame holds one of {FD_LENGTHS} bytes, got {length}")
    head = 36 if extended else 17
    nominal = head + (head - 1) // 4 + 13
    dynamic = 5 + 8 * length
    crc = 17 if length <= 16 else 21
    data = dynamic + dynamic // 4 + 4 + crc + 1 + (4 + crc - 1) // 4
    return nominal, data


@dataclass(frozen=True)
class BusLoad:
    """Result of a bus-load computation."""

    load: float  # fraction of the bitrate, 0..1+
    bits_per_second: float
    bitrate: int
    per_message: dict[str, float] = field(default_factory=dict)  # bit/s per message
    data_bitrate: int | None = None  # CAN FD data phase; bit/s are then nominal-bit equivalents

    def summary(self) -> str:
        """One line, e.g. ``bus load 54.5 % of 500 kbit/s (272700 bit/s, worst-case stuffing)``."""
        fd = (f", CAN FD data phase {self.data_bitrate / 1e6:g} Mbit/s"
              if self.data_bitrate else "")
        return (
            f"bus load {100 * self.load:.1f} % of {self.bitrate / 1000:g} kbit/s "
            f"({self.bits_per_second:.0f} bit/s, worst-case stuffing{fd})"
        )


def bus_load(
    messages: Iterable[tuple[str, int, float]] | Iterable[tuple[str, int, float, bool]],
    bitrate: int = DEFAULT_BITRATE,
) -> BusLoad:
    """Load of ``messages`` given as ``(name, dlc, rate_hz)`` or ``(name, dlc, rate_hz,
    extended)`` at ``bitrate`` [bit/s]."""
    if bitrate <= 0:
        raise ValueError(f"bitrate must be positive, got {bitrate}")
    per: dict[str, float] = {}
    for entry in messages:
        name, dlc, rate = entry[0], entry[1], entry[2]
        extended = bool(entry[3]) if len(entry) > 3 else False
        per[name] = per.get(name, 0.0) + frame_bits(dlc, extended=extended) * float(rate)
    total = sum(per.values())
    return BusLoad(total / bitrate, total, int(bitrate), per)


def loop_bus_load(
    loop_rate: float,
    *,
    sensors: str = "estimated",
    bitrate: int = DEFAULT_BITRATE,
    db: object | None = None,
    secured: bool = False,
    data_bitrate: int = FD_DATA_BITRATE,
    fd: bool = False,
    bitrate_switch: bool = True,
) -> BusLoad:
    """Load of this project's traffic: Sensors and CurrentCommand every tick (plus
    SensorsTrueVel with ``sensors="ideal"``), EcuStatus and BenchStatus at 10 Hz.

    Frame lengths are read from the DBC (``db``, a cantools database; the shipped one if None).
    ``fd``: every frame is a CAN FD frame of its DBC length (rounded up to a CAN FD length);
    ``secured``: every frame is a SecOC CAN FD frame (20 bytes). Their data phase is at
    ``data_bitrate`` [bit/s] with ``bitrate_switch``, else at ``bitrate``.
    """
    if sensors not in ("estimated", "ideal"):
        raise ValueError(f"sensors must be 'estimated' or 'ideal', got {sensors!r}")
    if db is None:
        db = load_database()
    per_tick = ["CurrentCommand", "Sensors"] + (["SensorsTrueVel"] if sensors == "ideal" else [])
    entries = []
    for name in per_tick + ["EcuStatus", "BenchStatus"]:
        msg = db.get_message_by_name(name)  # type: ignore[attr-defined]
        rate = loop_rate if name in per_tick else STATUS_RATE
        entries.append((name, msg.length, rate, msg.is_extended_frame))
    if not (secured or fd):
        return bus_load(entries, bitrate)
    data_rate = data_bitrate if bitrate_switch else bitrate
    per: dict[str, float] = {}
    for name, length, rate, extended in entries:
        length = SECURED_LENGTH if secured else min(n for n in FD_LENGTHS if n >= length)
        nominal, data = fd_frame_bits(length, extended=extended)
        per[name] = (nominal + data * bitrate / data_rate) * rate  # nominal-bit equivalents
    total = sum(per.values())
    return BusLoad(total / bitrate, total, int(bitrate), per, int(data_rate))


def check_bus_load(load: BusLoad, *, force: bool = False) -> BusLoad:
    """Warn (:class:`BusLoadWarning`) above 80 %; raise :class:`BusOverloadError` above
    100 % unless ``force`` (then it only warns). Returns ``load`` unchanged."""
    if load.load > ERROR_LOAD and not force:
        raise BusOverloadError(
            f"{load.summary()}: beyond 100 %, frames would queue and be delayed "
            "(lower the loop rate, raise the bitrate, or force)"
        )
    if load.load > WARN_LOAD:
        warnings.warn(f"{load.summary()}: above 80 %", BusLoadWarning, stacklevel=2)
    return load
