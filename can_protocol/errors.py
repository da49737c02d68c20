"""Exceptions of :mod:`can_protocol`.

::

    CanProtocolError
     +-- DatabaseLayoutError    the DBC holds a layout the fast codec cannot compile
     +-- UnknownMessageError    no message of that name or ID in the DBC (also a KeyError)
     +-- SignalRangeError       a value does not fit its signal (also a ValueError)
     +-- BusOverloadError       declared traffic exceeds the bitrate
 +-- BusUnavailableError    the CAN bus cannot be opened (or a virtual one created)
     |    +-- BusOptionError     python-can's bus options that the interface cannot take
     +-- TraceError             a trace file is missing or cannot be parsed

and :class:`OneLineErrorParser`, the parser of every command (``hil-run``, ``ecu-run``,
``can-trace``): a usage error is one line and exit 2.
"""

from __future__ import annotations

import argparse

__all__ = [
    "BusOptionError",
    "BusOverloadError",
    "BusUnavailableError",
    "CanProtocolError",
    "DatabaseLayoutError",
    "OneLineErrorParser",
    "SignalRangeError",
    "TraceError",
    "UnknownMessageError",
]


class CanProtocolError(Exception):
    """Base of every error raised by :mod:`can_protocol`."""


class DatabaseLayoutError(CanProtocolError):
    """The DBC holds a message layout the codec does not support."""


class UnknownMessageError(CanProtocolError, KeyError):
    """No message of that name or ID in the database."""

    def __str__(self) -> str:  # KeyError would print the repr of the argument
        return str(self.args[0]) if self.args else ""


class SignalRangeError(CanProtocolError, ValueError):
    """A physical value is missing, not finite, or outside its signal's declared range."""

    def __init__(
        self,
        message: str,
        signal: str,
        value: object,
        minimum: float | None = None,
        maximum: float | None = None,
    ) -> None:
        self.message_name = message
        self.signal = signal
        self.value = value
        self.minimum = minimum
        self.maximum = maximum
        if minimum is None:
            text = f"{message}.{signal}: invalid value {value!r}"
        else:
            text = f"{message}.{signal} = {value!r} outside [{minimum}, {maximum}]"
        super().__init__(text)


class BusOverloadError(CanProtocolError):
    """The declared frames and rates load the bus beyond 100 % of its bitrate."""


class BusUnavailableError(CanProtocolError):
    """The CAN bus cannot be opened with the given options (or vcan0 cannot be created)."""


class BusOptionError(BusUnavailableError):
    """A bus option the interface cannot take (``--fd`` without CAN FD, ``--timing`` where
    python-can takes none, a ``--bus-kwargs`` key its bus class does not name)."""


class TraceError(CanProtocolError):
    """A trace (log) file is missing, unreadable or not in a known format."""


class OneLineErrorParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line (no 25-line usage dump), exit 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")
