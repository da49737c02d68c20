"""The CAN trace of a run: every frame the bench sends or receives on its IDs, in candump's log
format, and beside it every frame it refused and why.

``candump.log`` names the channel the user knows (``vcan0``, ``can0``; for UDP multicast a name
the user gives, default ``vcan0``), so ``log2asc -I candump.log vcan0`` and ``canplayer
vcan0=vcan0 -I candump.log`` work as they are. Frames the bench sent end in ``T``, frames it
received in ``R``. ``candump.rejected.csv`` holds one line per refused frame (``timestamp,
id, message, reason``; the reasons of :mod:`can_protocol.reception`); ``can-trace stats``
reads it when it lies beside the log.
"""

from __future__ import annotations

from pathlib import Path

import can

from can_protocol.trace import rejects_path

#: Lines of the rejection log at most; beyond, refusals are only counted.
MAX_REJECT_LINES = 200_000


def trace_channel_name(interface: str, channel: str, given: str | None = None) -> str:
    """The channel name a trace carries: ``given``, else the SocketCAN channel, else
    ``vcan0`` (UDP multicast and the virtual bus have no name a CAN tool knows)."""
    if given:
        return given
    if interface in ("udp_multicast", "virtual"):
        return "vcan0"
    return channel


class TraceRecorder:
    """Write the frames the bench sends or receives to candump's log format, and its refusals.

    Optionally a second trace through python-can's writers (``.asc`` or ``.blf``).
    """

    def __init__(self, folder: Path, channel_name: str, extra_format: str | None = None):
        self.path = Path(folder) / "candump.log"
        self.channel_name = channel_name
        self._writers: list[can.Listener] = [
            can.CanutilsLogWriter(self.path, channel=channel_name)]
        if extra_format:
            self._writers.append(can.Logger(Path(folder) / f"trace.{extra_format}"))
        self.frames = 0
        self.rejects_path = rejects_path(self.path)
        self._rejects = open(self.rejects_path, "w")  # noqa: SIM115 - closed in close()
        self._rejects.write("timestamp,id,message,reason\n")
        self.rejects_logged = 0
        self.rejects_not_logged = 0

    def write(self, msg: can.Message, rx: bool = True) -> None:
        """Log one frame (its ``timestamp`` is kept): ``rx`` False for a frame the bench sent."""
        msg.is_rx = rx
        msg.channel = self.channel_name
        for w in self._writers:
            w.on_message_received(msg)
        self.frames += 1

    def reject(self, msg: can.Message, message: str, reason: str) -> None:
        """Log one refused frame and why."""
        if self.rejects_logged >= MAX_REJECT_LINES:
            self.rejects_not_logged += 1
            return
        ext = "x" if msg.is_extended_id else ""
        self._rejects.write(f"{msg.timestamp:.6f},{msg.arbitration_id:03X}{ext},{message},"
                            f"{reason}\n")
        self.rejects_logged += 1

    def flush(self) -> None:
        """Push buffered lines to the files."""
        for w in self._writers:
            f = getattr(w, "file", None)
            if f is not None and not f.closed:
                f.flush()
        if not self._rejects.closed:
            self._rejects.flush()

    def close(self) -> None:
        """Flush and close every writer."""
        for w in self._writers:
            w.stop()
        self._rejects.close()
