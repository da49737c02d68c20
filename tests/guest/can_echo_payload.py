"""Guest-side payload: a two-process SocketCAN ping-pong over python-can.

Run inside the QEMU guest (see ``qemu_guest.py``), one process per role::

    python can_echo_payload.py respond --count N --ready FILE --report responder.json
    python can_echo_payload.py send    --count N --ready FILE --report sender.json

The responder opens ``socketcan``/``vcan0``, touches ``--ready`` and answers each request
``(id, data)`` with ``(id ^ ANSWER_XOR, bytes(255 - b for b in data))``, keeping the
extended-ID flag. The sender waits for ``--ready``, sends request ``i``, waits for its answer
and only then sends ``i + 1``; it records each round trip [s]. Both write a JSON report of
the frames they saw. The wire format is restated independently by the host-side test.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import can

ANSWER_XOR = 0x400  # answer ID = request ID ^ 0x400 (both 11-bit and 29-bit requests)
TIMEOUT_S = 5.0  # per answer [s]
DEADLINE_S = 120.0  # for the whole exchange and for the ready file [s]; TCG is slow


def request(i: int) -> can.Message:
    """Request ``i``: DLC ``i % 9``, bytes ``(i + 7k) mod 256``; every 3rd one extended."""
    extended = i % 3 == 2
    arb = (0x1A000000 | i) if extended else (0x100 + i % 0x100)
    data = bytes((i + 7 * k) % 256 for k in range(i % 9))
    return can.Message(arbitration_id=arb, data=data, is_extended_id=extended)


def _frame(msg: can.Message) -> dict:
    return {"id": msg.arbitration_id, "ext": msg.is_extended_id, "data": msg.data.hex()}


def _bus() -> can.BusABC:
    return can.Bus(interface="socketcan", channel="vcan0")


def respond(count: int, ready: Path, report: Path) -> int:
    seen = []
    with _bus() as bus:
        ready.write_text("ready\n")
        deadline = time.monotonic() + DEADLINE_S
        while len(seen) < count and time.monotonic() < deadline:
            msg = bus.recv(timeout=1.0)
            if msg is None:
                continue
            seen.append(_frame(msg))
            bus.send(can.Message(arbitration_id=msg.arbitration_id ^ ANSWER_XOR,
                                 data=bytes(255 - b for b in msg.data),
                                 is_extended_id=msg.is_extended_id))
        info = {"role": "responder", "interface": type(bus).__name__,
                "channel": bus.channel_info, "received": seen}
    report.write_text(json.dumps(info))
    return 0 if len(seen) == count else 1


def send(count: int, ready: Path, report: Path) -> int:
    deadline = time.monotonic() + DEADLINE_S
    while not ready.exists():
        if time.monotonic() > deadline:
            print("sender: the responder never became ready", file=sys.stderr)
            return 2
        time.sleep(0.01)
    sent, answers, rtts, lost = [], [], [], 0
    with _bus() as bus:
        for i in range(count):
            req = request(i)
            t0 = time.perf_counter()
            bus.send(req)
            ans = bus.recv(timeout=TIMEOUT_S)
            rtt = time.perf_counter() - t0
            sent.append(_frame(req))
            if ans is None:
                lost += 1
                continue
            rtts.append(rtt)
            answers.append(_frame(ans))
        info = {"role": "sender", "interface": type(bus).__name__,
                "channel": bus.channel_info, "sent": sent, "answers": answers, "lost": lost,
                "rtt_s": rtts, "rtt_median_s": statistics.median(rtts) if rtts else None}
    report.write_text(json.dumps(info))
    return 0 if lost == 0 else 1


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("role", choices=("send", "respond"))
    ap.add_argument("--count", type=int, default=200)
    ap.add_argument("--ready", type=Path, required=True)
    ap.add_argument("--report", type=Path, required=True)
    a = ap.parse_args(argv)
    return (send if a.role == "send" else respond)(a.count, a.ready, a.report)


if __name__ == "__main__":
    sys.exit(main())
