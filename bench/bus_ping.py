"""The sending side of the bus round trip (:mod:`bench.bus_latency`), on its own so that a
slow guest imports only python-can and the codec.

    python -m bench.bus_ping --interface socketcan --channel vcan0 --json out.json

It sends one ``Sensors`` frame per period, waits for the ``CurrentCommand`` that echoes its
counter, and records the time between (user space to user space, ``perf_counter``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import can
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import pct  # noqa: E402
from can_protocol import FrameCodec  # noqa: E402
from can_protocol.errors import BusUnavailableError  # noqa: E402
from can_protocol.transport import open_bus  # noqa: E402


def ping_pong(bus: can.BusABC, count: int, period_s: float = 0.002,
              timeout_s: float = 0.05, warmup: int = 20, secoc: object | None = None) -> dict:
    """Send ``count`` Sensors frames, one per period; round-trip times of their answers.
    With ``secoc`` (a :class:`can_protocol.secoc.SecOc`) the frames are secured and the
    answers verified, both inside the timed span."""
    tx, rx = FrameCodec(), FrameCodec()
    cmd_id = rx.frame_id("CurrentCommand")
    rtt: list[float] = []
    lost = 0
    clock = time.perf_counter
    t_next = clock()
    for i in range(count + warmup):
        t_next += period_s
        counter = i % 16
        phase = 2e-3 * np.sin(0.01 * i)
        msg = tx.encode("Sensors", {"body_acc": 10 * phase, "wheel_acc": 100 * phase,
                                    "susp_defl": phase}, counter=counter)
        t0 = clock()
        bus.send(msg if secoc is None else secoc.secure(msg))
        got = None
        while got is None:
            left = t0 + timeout_s - clock()
            if left <= 0:
                break
            m = bus.recv(timeout=left)
            if m is None or m.arbitration_id != cmd_id or m.is_extended_id:
                continue
            if secoc is not None:
                m = secoc.verify(m).authentic
                if m is None:
                    continue
            dec = rx.decode(m)
            if dec.values.get("sensor_counter") == counter:
                got = clock() - t0
        if i >= warmup:
            if got is None:
                lost += 1
            else:
                rtt.append(got)
        pause = t_next - clock()
        if pause > 0:
            time.sleep(pause)
    us = np.asarray(rtt) * 1e6
    p50, p99, p999 = pct(us)
    return {"count": count, "answered": int(us.size), "lost": lost, "period_s": period_s,
            "rtt_us": {"p50": round(p50, 1), "p99": round(p99, 1), "p999": round(p999, 1),
                       "max": round(float(us.max()), 1) if us.size else None,
                       "min": round(float(us.min()), 1) if us.size else None}}


def main(argv: list[str] | None = None) -> int:
    """``bus_ping --interface I --channel C --json FILE``: round trips on that bus."""
    ap = argparse.ArgumentParser(prog="bus_ping", description=__doc__.splitlines()[0])
    ap.add_argument("--interface", required=True)
    ap.add_argument("--channel", required=True)
    ap.add_argument("--count", type=int, default=300)
    ap.add_argument("--period", type=float, default=0.02)
    ap.add_argument("--json", type=Path, required=True)
    a = ap.parse_args(argv)
    try:
        bus = open_bus(interface=a.interface, channel=a.channel)
    except BusUnavailableError as exc:
        print(f"bus_ping: error: {exc}", file=sys.stderr)
        return 2
    try:
        res = ping_pong(bus, a.count, a.period, timeout_s=max(0.05, 5 * a.period))
    finally:
        bus.shutdown()
    a.json.write_text(json.dumps(res))
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
