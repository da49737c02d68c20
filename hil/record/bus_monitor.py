"""The bus monitor: a separate, non-real-time process that hears every frame on the run's bus.

The bench's own socket receives only the IDs it consumes or sends (in the kernel on SocketCAN),
and its tick reads a bounded number of frames; so what else crossed the bus is counted here,
per ID, at normal priority (nice 10) beside the ECU, never in the tick. With a full trace it
also logs every frame it hears to ``candump_full.log`` (candump's log format, the channel name
of the run's trace, every frame marked ``R``: a listener sends nothing).

::

    python -m hil.record.bus_monitor --interface socketcan --channel vcan0 --out RUN
                                     [--full-trace] [--log-channel vcan0] [--fd] [...]

takes python-can's bus options (:mod:`can_protocol.bus_options`: the run hands it the same
options as the ECU, ``--fd``, ``--bus-kwargs`` and the rest included) and

prints ``bus-monitor: ready`` once its bus is open, and on SIGTERM/SIGINT writes
``RUN/bus_monitor.json``: ``frames``, ``per_id`` (``{"0x100": n, ...}``), ``fd_frames``,
``seconds``, ``socket_drops`` (frames the kernel dropped for this listener: its counts are a
lower bound when that is not 0), ``bus`` (the options it opened its bus with).
"""

from __future__ import annotations

import argparse
import json
import os
import selectors
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import can

from can_protocol.bus_options import CanBusOptions, add_bus_options, open_checked
from can_protocol.errors import CanProtocolError
from can_protocol.reception import id_key
from can_protocol.transport import enlarge_receive_buffer, socket_drops
from rt_process import child_setup, module_argv, stop_child

READY = "bus-monitor: ready"
RESULT = "bus_monitor.json"
FULL_TRACE = "candump_full.log"
NICE = 10
#: [s] The monitor reads what waits, then sleeps this long: a reader blocked on its socket
#: would be woken by every frame, and each sender would pay for the wake-up (an interrupt to
#: the monitor's CPU, the ECU's, on every Sensors frame the bench sends). 10 ms of frames is
#: about 30 at 1 kHz, 150 at 5 kHz: far below the socket's receive buffer.
POLL_S = 0.01
READS_PER_WAKE = 1000  # frames read at most between two looks at the stop flag
STOP_READS = 100_000  # frames read at most once stopped (what waited, under a flood a part)


class BusMonitor:
    """The monitor process of one run: start, wait until it listens, stop and read its counts."""

    def __init__(self, options: CanBusOptions, folder: Path, *, full_trace: bool = False,
                 trace_channel: str = "vcan0", cpu: int | None = None):
        self.folder = Path(folder)
        cmd = [*module_argv("hil.record.bus_monitor"), *options.argv(), "--out",
               str(self.folder), "--log-channel", trace_channel]
        cmd += ["--full-trace"] if full_trace else []
        self._log = open(self.folder / "bus_monitor.log", "w")  # noqa: SIM115 - closed in stop()
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=self._log, text=True,
                                     env=dict(os.environ, PYTHONUNBUFFERED="1"),
                                     preexec_fn=child_setup)
        if cpu is not None:
            try:
                os.sched_setaffinity(self.proc.pid, {cpu})
            except OSError:
                pass

    def wait_ready(self, timeout_s: float) -> bool:
        """True once the monitor listens; False if it failed or did not within the time."""
        sel = selectors.DefaultSelector()
        sel.register(self.proc.stdout, selectors.EVENT_READ)
        deadline = time.monotonic() + timeout_s
        try:
            while time.monotonic() < deadline and self.proc.poll() is None:
                if sel.select(timeout=0.1) and READY in self.proc.stdout.readline():
                    return True
            return False
        finally:
            sel.close()

    def stop(self, timeout_s: float = 10.0) -> dict | None:
        """SIGTERM, wait, and return its counts (None if it wrote none)."""
        stop_child(self.proc, timeout_s)
        self._log.close()
        try:
            return json.loads((self.folder / RESULT).read_text())
        except (OSError, ValueError):
            return None


class _Tally:
    """What the monitor heard: frames per ID, CAN FD frames, datagrams that were no frame."""

    def __init__(self, writer: can.Listener | None, channel: str):
        self.writer, self.channel = writer, channel
        self.per_id: dict[str, int] = {}
        self.counts = {"frames": 0, "fd_frames": 0, "undecodable": 0}

    def read_waiting(self, bus: can.BusABC, limit: int) -> int:
        """Read and count what waits on ``bus``, at most ``limit`` reads; the frames read."""
        n = 0
        for _ in range(limit):
            try:
                msg = bus.recv(0.0)
            except can.CanOperationError:
                self.counts["undecodable"] += 1
                continue
            if msg is None:
                break
            n += 1
            self.counts["frames"] += 1
            self.counts["fd_frames"] += msg.is_fd
            key = id_key(msg)
            self.per_id[key] = self.per_id.get(key, 0) + 1
            if self.writer is not None:
                msg.is_rx, msg.channel = True, self.channel
                self.writer.on_message_received(msg)
        return n


def _listen(bus: can.BusABC, writer: can.Listener | None, channel: str, stop: dict) -> dict:
    """Count (and log, under ``channel``) every frame until ``stop["flag"]``, then what waits
    still (at most ``STOP_READS`` frames: a flood never empties the socket): read what waits,
    then sleep ``POLL_S``, never blocked on the socket (see ``POLL_S``)."""
    tally = _Tally(writer, channel)
    t0 = time.monotonic()
    while not stop["flag"]:
        if tally.read_waiting(bus, READS_PER_WAKE) == 0:
            time.sleep(POLL_S)
    tally.read_waiting(bus, STOP_READS)
    return {**tally.counts, "per_id": dict(sorted(tally.per_id.items())),
            "seconds": round(time.monotonic() - t0, 3), "socket_drops": socket_drops(bus)}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the monitor process."""
    ap = argparse.ArgumentParser(prog="bus-monitor", description=__doc__.splitlines()[0])
    add_bus_options(ap)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--full-trace", action="store_true")
    ap.add_argument("--log-channel", dest="trace_channel", default="vcan0")
    args = ap.parse_args(argv)
    options = CanBusOptions.from_namespace(args)
    os.nice(NICE)
    stop = {"flag": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(flag=True))
    signal.signal(signal.SIGINT, lambda *_: stop.update(flag=True))
    try:
        bus = open_checked(options)
    except CanProtocolError as exc:
        print(f"bus-monitor: error: {exc}", file=sys.stderr)
        return 2
    enlarge_receive_buffer(bus)  # it reads in bursts (POLL_S)
    writer = (can.CanutilsLogWriter(args.out / FULL_TRACE, channel=args.trace_channel)
              if args.full_trace else None)
    print(READY, flush=True)
    try:
        result = _listen(bus, writer, args.trace_channel, stop)
    finally:
        bus.shutdown()
        if writer is not None:
            writer.stop()
    result["bus"] = options.to_json()
    (args.out / RESULT).write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
