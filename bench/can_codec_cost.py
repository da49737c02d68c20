"""Cost of one CAN frame through the codec: encode + decode of a Sensors frame [us].

Usage: ``python bench/can_codec_cost.py [N]``. Prints the fast codec's cost per frame and,
for comparison, cantools' own encode + decode of the same frame.
"""

from __future__ import annotations

import sys
import time

from can_protocol import FrameCodec


def _per_frame_us(fn, n: int) -> float:
    best = float("inf")
    for _ in range(5):
        t0 = time.perf_counter_ns()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter_ns() - t0) / n / 1000.0)
    return best


def main(n: int = 20000) -> None:
    tx, rx = FrameCodec(), FrameCodec()
    values = {"body_acc": 1.234, "wheel_acc": -87.5, "susp_defl": 0.0123}

    def fast() -> None:
        rx.decode(tx.encode("Sensors", values))

    msg = tx.db.get_message_by_name("Sensors")
    full = dict(values, crc=0, counter=0)

    def slow() -> None:
        msg.decode(msg.encode(full))

    fast_us = _per_frame_us(fast, n)
    slow_us = _per_frame_us(slow, n // 4)
    cmd = {
        "current": 1.5,
        "c_demand": 2500.0,
        "sensor_counter": 3,
        "ecu_state": 0,
        "sensors_ideal": 0,
    }
    cmd_us = _per_frame_us(lambda: rx.decode(tx.encode("CurrentCommand", cmd)), n)
    print(f"FrameCodec encode+decode Sensors:        {fast_us:6.2f} us/frame")
    print(f"FrameCodec encode+decode CurrentCommand: {cmd_us:6.2f} us/frame")
    print(f"cantools   encode+decode Sensors:        {slow_us:6.2f} us/frame (no E2E)")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20000)
