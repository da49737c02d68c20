"""Enumerations carried in the status frames (mirrors the DBC's value tables and comments)."""

from __future__ import annotations

import enum

__all__ = ["BENCH_STATES", "CONTROLLER_IDS", "ECU_STATES", "EcuFault"]

#: ``ecu_state`` in CurrentCommand and EcuStatus.
ECU_STATES = {"normal": 0, "failsafe": 1, "startup": 2}

#: ``bench_state`` in BenchStatus.
BENCH_STATES = {"init": 0, "running": 1, "stopping": 2, "done": 3, "error": 4}

#: ``controller_id`` in EcuStatus (the control-law names of ``ecu.laws.make_law``).
CONTROLLER_IDS = {
    "passive": 0,
    "skyhook": 1,
    "groundhook": 2,
    "hybrid": 3,
    "add": 4,
    "sh-add": 5,
    "wv": 6,
    "wc": 7,
    "mixed": 8,
}


class EcuFault(enum.IntFlag):
    """Bits of ``EcuStatus.fault_codes``."""

    NONE = 0
    SENSOR_TIMEOUT = 0x01  # watchdog: no usable Sensors frame within the timeout (failsafe)
    CRC_ERROR = 0x02  # a frame with a wrong CRC in the last status period
    LOST_FRAMES = 0x04  # a counter gap in the last status period
    REPEATED_FRAME = 0x08  # a repeated counter in the last status period
    TRUEVEL_MISSING = 0x10  # ideal sensors: no usable SensorsTrueVel for the last Sensors
    DECODE_ERROR = 0x20  # a command could not be encoded (value out of range) or similar
    IMPLAUSIBLE = 0x40  # a Sensors frame with values outside the physical range, refused
    UNTRUSTED_FRAME = 0x80  # refused by SecOC, a counter jump, a wrong length, or a frame
    # someone else sent on the ECU's own IDs (latched one status period); held as long as a
    # second sender is seen on an ID the ECU receives (can_protocol.intrusion): the
    # untrusted-sender flag
