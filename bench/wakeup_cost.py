"""What one frame costs the sender on python-can's UDP multicast, by what the receiver does.

    python -m bench.wakeup_cost [--frames 3000] [--gap-us 500]

The sender (pinned to the bench's CPU, SCHED_FIFO 80 when allowed) sends one datagram of a
frame's size every ``--gap-us`` and times the ``sendto`` alone (``perf_counter_ns``). The
receiver is a second process on the other CPU (SCHED_FIFO 70), in turn: none at all, one
blocked in ``select`` as the ECU waits for its frames (the sender's system call must wake it
on the other CPU), and one that polls the socket without blocking (nothing to wake). The
difference between the blocked and the polling receiver is what a cross-CPU wake-up costs
the sender on this machine: on a VM, an inter-processor interrupt through the hypervisor.
"""

from __future__ import annotations

import argparse
import json
import os
import select
import socket
import subprocess
import sys
import time
from pathlib import Path

import can

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import bench_cpu, pct  # noqa: E402
from can_protocol.transport import keep_on_loopback  # noqa: E402
from rt_process import prepare_realtime, release_realtime  # noqa: E402

GROUP = "239.74.183.203"  # a group of its own: no run's bus
PORT = 43113  # python-can's udp_multicast port
FRAME_BYTES = 90  # about a packed python-can message of 8 data bytes
RECEIVERS = ("none", "blocked", "polling")


def _open() -> can.BusABC:
    """python-can's bus on :data:`GROUP`, kept on loopback (its socket is timed directly)."""
    bus = can.Bus(interface="udp_multicast", channel=GROUP, port=PORT)
    keep_on_loopback(bus)
    return bus


def receive(how: str, seconds: float, cpu: int | None) -> None:
    """The receiver: say ``ready``, then read for ``seconds`` [s], blocked or polling."""
    prepare_realtime(cpu, priority=70, lock_memory=False)
    bus = _open()
    sock = bus._multicast._socket
    print("ready", flush=True)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if how == "blocked":
            if select.select([sock], [], [], 0.05)[0]:
                sock.recv(4096)
        else:
            try:
                sock.recv(4096, socket.MSG_DONTWAIT)
            except BlockingIOError:
                pass
    bus.shutdown()


def send_times_us(sock: socket.socket, frames: int, gap_s: float) -> list[float]:
    """``sendto`` durations [us] of ``frames`` datagrams, ``gap_s`` [s] apart; the sender's
    own looped-back copy, where the kernel does not drop it (``keep_on_loopback``), is read
    off between them."""
    out = []
    payload = bytes(FRAME_BYTES)
    for _ in range(frames):
        t0 = time.perf_counter_ns()
        sock.sendto(payload, (GROUP, PORT))
        out.append((time.perf_counter_ns() - t0) / 1e3)
        while True:
            try:
                sock.recv(4096, socket.MSG_DONTWAIT)
            except BlockingIOError:
                break
        time.sleep(gap_s)
    return out


def measure(frames: int, gap_us: float) -> dict:
    """``sendto`` percentiles [us] with each kind of receiver of :data:`RECEIVERS` (this
    process is set up for real time meanwhile, and given back after)."""
    cpus = sorted(os.sched_getaffinity(0))
    tx_cpu, rx_cpu = bench_cpu(), (cpus[0] if len(cpus) > 1 else None)
    prepare_realtime(tx_cpu, priority=80, lock_memory=False)
    bus = _open()
    try:
        return {"frames": frames, "gap_us": gap_us, "frame_bytes": FRAME_BYTES,
                "sender_cpu": tx_cpu,
                "receiver_cpu": rx_cpu,
                **{how: _with_receiver(how, bus._multicast._socket, frames, gap_us, rx_cpu)
                   for how in RECEIVERS}}
    finally:
        bus.shutdown()
        release_realtime()


def _with_receiver(how: str, sock: socket.socket, frames: int, gap_us: float,
                   rx_cpu: int | None) -> dict:
    """The ``sendto`` percentiles [us] while a receiver of kind ``how`` runs on ``rx_cpu``."""
    child = None
    if how != "none":
        seconds = frames * gap_us * 1e-6 * 2 + 2.0
        child = subprocess.Popen([sys.executable, __file__, "--receiver", how, "--seconds",
                                  str(seconds), "--cpu", str(rx_cpu)],
                                 stdout=subprocess.PIPE, text=True)
        child.stdout.readline()
        time.sleep(0.2)
    try:
        p50, p90, p99 = pct(send_times_us(sock, frames, gap_us * 1e-6), (50, 90, 99))
        return {"p50": round(p50, 2), "p90": round(p90, 2), "p99": round(p99, 2)}
    finally:
        if child is not None:
            child.kill()
            child.wait()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=3000)
    ap.add_argument("--gap-us", type=float, default=500.0)
    ap.add_argument("--receiver", choices=RECEIVERS[1:], help=argparse.SUPPRESS)
    ap.add_argument("--seconds", type=float, default=10.0, help=argparse.SUPPRESS)
    ap.add_argument("--cpu", help=argparse.SUPPRESS)  # the receiver's (the sender is pinned)
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = ap.parse_args()
    if args.receiver:
        receive(args.receiver, args.seconds, None if args.cpu == "None" else int(args.cpu))
        return 0
    res = measure(args.frames, args.gap_us)
    if args.json:
        print(json.dumps(res))
        return 0
    print(f"sendto of one {FRAME_BYTES}-byte datagram, every {args.gap_us:g} us, "
          f"{args.frames} frames, sender CPU {res['sender_cpu']}, receiver CPU "
          f"{res['receiver_cpu']}:")
    for how in RECEIVERS:
        q = res[how]
        print(f"  receiver {how:8s} p50/p90/p99 {q['p50']:.1f} / {q['p90']:.1f} / "
              f"{q['p99']:.1f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
