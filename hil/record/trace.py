"""The CAN trace of a run: every frame the bench sends or receives on its IDs, in candump's log
format, and beside it every frame it refused and why.

``candump.log`` names the channel the user knows (``vcan0``, ``can0``; for UDP multicast a name
the user gives, default ``vcan0``), so ``log2asc -I candump.log vcan0`` and ``canplayer
vcan0=vcan0 -I candump.log`` work as they are. Frames the bench sent end in ``T``, frames it
received in ``R``. ``candump.rejected.csv`` holds one line per refused frame (``timestamp,
id, message, reason``; the reasons of :mod:`can_protocol.reception`); ``can-trace stats``
reads it when it lies beside the log.

``write`` only queues the frame, so that the real-time tick formats no text; ``drain``
(the scheduler's idle time) and ``flush`` write them, in the order of their timestamps: a
received frame carries the kernel's receive time (python-can's ``Message.timestamp``, from
``SO_TIMESTAMPNS`` on SocketCAN and UDP multicast), a sent one the time just before its send,
and a frame that waited in the socket is read after frames the bench sent later. ``settle(t)``
says that every frame received up to ``t`` has been read (the socket was found empty):
``drain`` writes only frames up to the newest such time, so that none comes after a later
one (python-can's log writer would raise its timestamp to the one before it), and ``flush``
and ``close`` write the rest. ``candump.log`` is flushed with the
channels, so a killed run keeps it. ``extra_format`` adds a second trace: ``asc`` or ``blf``
through python-can's writers, or ``mf4``, ASAM MDF4 bus logging (:mod:`hil.record.mdf`).
python-can's MF4 writer costs about 65 us a frame, so for ``mf4`` the drained frames are
kept in compact byte chunks (83 bytes a frame: up to 64 data bytes) and the file is written
once, at ``close``.
"""

from __future__ import annotations

import heapq
import itertools
import struct
from collections import deque
from pathlib import Path

import can
import numpy as np

from can_protocol.codec import database_path
from can_protocol.trace import read_trace, rejects_path
from hil.record.mdf import CAN_FD_MAX_DATA, CAN_FRAME_DTYPE, TRACE_MDF_NAME, write_can_frames

CANDUMP_NAME = "candump.log"
#: The formats of the extra trace beside candump.log (``--trace-format``): python-can's ASC
#: and BLF writers, or ASAM MDF4 bus logging.
TRACE_FORMATS = ("asc", "blf", "mf4")
_ROW = struct.Struct(f"<dBIBBB{CAN_FD_MAX_DATA}sBBB")  # timestamp, then CAN_FRAME_DTYPE's
_ROW_DTYPE = np.dtype([("timestamp", "<f8"), *CAN_FRAME_DTYPE.descr])
_CHUNK_FRAMES = 4096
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


class FrameBuffer:
    """CAN frames kept in memory as packed rows, in chunks (no large copy as it grows)."""

    def __init__(self) -> None:
        self._chunks: list[bytearray] = [bytearray()]
        self._in_chunk = 0
        self.frames = 0

    def on_message_received(self, msg: can.Message) -> None:
        """Keep one frame (timestamp, ID, flags, its data bytes, direction, CAN FD and bit
        rate switch)."""
        if self._in_chunk == _CHUNK_FRAMES:
            self._chunks.append(bytearray())
            self._in_chunk = 0
        data = bytes(msg.data[:CAN_FD_MAX_DATA])
        self._chunks[-1] += _ROW.pack(msg.timestamp or 0.0, 0, msg.arbitration_id,
                                      int(msg.is_extended_id), msg.dlc, len(data), data,
                                      0 if msg.is_rx else 1, int(msg.is_fd),
                                      int(msg.is_fd and msg.bitrate_switch))
        self._in_chunk += 1
        self.frames += 1

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """(frames as CAN_FRAME_DTYPE records, timestamps [s]). A timestamp earlier than the
        one before it (a frame the socket stamped before the bench's last send) is raised to
        it, as python-can's log writers do: an MDF master channel never goes back."""
        rows = np.frombuffer(b"".join(self._chunks), dtype=_ROW_DTYPE)
        frames = np.empty(rows.size, dtype=CAN_FRAME_DTYPE)
        for name in CAN_FRAME_DTYPE.names:
            frames[name] = rows[name]
        stamps = rows["timestamp"]
        return frames, (np.maximum.accumulate(stamps) if stamps.size else stamps.copy())


class TraceRecorder:
    """Write every frame the bench sends or receives to candump's log format, and optionally
    to a second trace (``extra_format``: asc, blf or mf4); ``database`` is the DBC the MDF4
    trace carries as attachment (default: the shipped one)."""

    def __init__(self, folder: Path, channel_name: str, extra_format: str | None = None,
                 database: Path | None = None):
        self.folder = Path(folder)
        self.path = self.folder / CANDUMP_NAME
        self.channel_name = channel_name
        self.database = Path(database) if database else database_path()
        self._writers: list[can.Listener] = [
            can.CanutilsLogWriter(self.path, channel=channel_name)]
        self._mdf_frames = FrameBuffer() if extra_format == "mf4" else None
        if extra_format and extra_format != "mf4":
            self._writers.append(can.Logger(self.folder / f"trace.{extra_format}"))
        self.frames = 0
        #: The wall time of the run's t = 0 [s since the epoch] (set by the real-time loop),
        #: the MDF4 trace's start time; None: its first frame's.
        self.t0_wall_s: float | None = None
        self._queue: list[tuple[float, int, can.Message]] = []  # a heap in time order
        self._order = itertools.count()
        self._settled = float("-inf")  # every frame received until then is queued
        self.rejects_path = rejects_path(self.path)
        self._rejects = open(self.rejects_path, "w")  # noqa: SIM115 - closed in close()
        self._rejects.write("timestamp,id,message,reason\n")
        self._reject_queue: deque[tuple[can.Message, str, str]] = deque()
        self.rejects_logged = 0
        self.rejects_not_logged = 0

    def write(self, msg: can.Message, rx: bool = True) -> None:
        """Log one frame (its ``timestamp`` is kept; ``rx`` False for a frame the bench sent):
        queued, formatted by :meth:`drain`."""
        msg.is_rx = rx
        msg.channel = self.channel_name
        heapq.heappush(self._queue, (msg.timestamp or 0.0, next(self._order), msg))
        self.frames += 1

    def settle(self, t: float) -> None:
        """Every frame received until ``t`` [s, the timestamps' clock] has been written to
        the trace: those up to ``t`` may go to the file."""
        if t > self._settled:
            self._settled = t

    def reject(self, msg: can.Message, message: str, reason: str) -> None:
        """Log one refused frame and why (queued like the frames)."""
        if self.rejects_logged + len(self._reject_queue) >= MAX_REJECT_LINES:
            self.rejects_not_logged += 1
            return
        self._reject_queue.append((msg, message, reason))

    def drain(self, limit: int | None = None, until: float | None = None) -> int:
        """Format and write up to ``limit`` queued frames (all when None), in time order, up
        to ``until`` [s] (default: the last :meth:`settle` time); how many."""
        n = 0
        queue = self._queue
        until = self._settled if until is None else until
        while queue and (limit is None or n < limit) and queue[0][0] <= until:
            msg = heapq.heappop(queue)[2]
            for w in self._writers:
                w.on_message_received(msg)
            if self._mdf_frames is not None:
                self._mdf_frames.on_message_received(msg)
            n += 1
        rejects = self._reject_queue
        while rejects and (limit is None or n < limit):
            msg, message, reason = rejects.popleft()
            ext = "x" if msg.is_extended_id else ""
            self._rejects.write(f"{msg.timestamp:.6f},{msg.arbitration_id:03X}{ext},{message},"
                                f"{reason}\n")
            self.rejects_logged += 1
            n += 1
        return n

    def flush(self) -> None:
        """Write every queued frame and push buffered lines to the file."""
        self.drain(until=float("inf"))
        self.flush_file()

    def flush_file(self) -> None:
        """Push the lines written so far to the file (queued frames stay queued)."""
        for w in self._writers:
            f = getattr(w, "file", None)
            if f is not None and not f.closed:
                f.flush()
        if not self._rejects.closed:
            self._rejects.flush()

    def close(self) -> None:
        """Write what is queued, flush and close every writer; write the MDF4 trace if one
        was asked for."""
        self.drain(until=float("inf"))
        for w in self._writers:
            w.stop()
        self._rejects.close()
        if self._mdf_frames is not None:
            frames, stamps = self._mdf_frames.arrays()
            write_can_frames(self.folder / TRACE_MDF_NAME, frames, stamps, self.database,
                             self.channel_name, self.t0_wall_s)
            self._mdf_frames = None


def cut_to_whole_lines(path: Path) -> int:
    """Cut a half line a killed run's writer left at the end of the text file ``path``; the
    bytes cut (0 when it ends with a line's end)."""
    data = Path(path).read_bytes()
    keep = data.rfind(b"\n") + 1
    if keep < len(data):
        with open(path, "r+b") as f:
            f.truncate(keep)
    return len(data) - keep


def trace_from_candump(folder: Path, extra_format: str | None,
                       database: Path | str | None = None,
                       t0_wall_s: float | None = None) -> Path | None:
    """The second trace (``extra_format``: asc, blf or mf4) a killed run asked for and never
    closed, written whole from its ``candump.log`` (an MDF4 trace starting at ``t0_wall_s``,
    as channels.mf4); None when none was asked for or there is no log."""
    folder = Path(folder)
    log = folder / CANDUMP_NAME
    if not extra_format or not log.is_file():
        return None
    cut_to_whole_lines(log)
    frames = read_trace(log)
    channel = str(frames[0].channel) if frames and frames[0].channel else "vcan0"
    if extra_format == "mf4":
        buffer = FrameBuffer()
        for msg in frames:
            buffer.on_message_received(msg)
        return write_can_frames(folder / TRACE_MDF_NAME, *buffer.arrays(),
                                Path(database) if database else database_path(), channel,
                                t0_wall_s)
    path = folder / f"trace.{extra_format}"
    writer = can.Logger(path)
    try:
        for msg in frames:
            writer.on_message_received(msg)
    finally:
        writer.stop()
    return path
