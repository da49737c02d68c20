"""Round trip of one sensor frame and its answer, per transport, with the real ECU answering.

    python -m bench.bus_latency [--count 2000] [--guest]

The client sends one ``Sensors`` frame, waits for the ``CurrentCommand`` that echoes its
counter, and records the time between (user space to user space, ``perf_counter``: two bus
hops plus the ECU's decode, estimation, control law, inverse model and encode). Frames go
out on a fixed period, one in flight at a time. Transports: python-can UDP multicast on
loopback here (``ecu-run`` spawned as its own process); SocketCAN ``vcan0`` in the QEMU guest
of ``tests/guest/qemu_guest.py`` (software-emulated CPU: figures are EMULATED, not this
machine's). The sending side is :mod:`bench.bus_ping` (what the guest runs).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.bus_ping import ping_pong  # noqa: E402
from bench.common import REPO  # noqa: E402
from can_protocol.bus_options import CanBusOptions  # noqa: E402
from can_protocol.secoc import SecOc  # noqa: E402
from hil.ecu_link.bus_choice import choose_bus, open_bus  # noqa: E402
from hil.ecu_link.ecu_process import EcuProcess  # noqa: E402


def measure_udp(count: int = 2000, period_s: float = 0.002, secoc_key: bytes | None = None
                ) -> dict:
    """UDP multicast on loopback, ``ecu-run`` spawned as its own process (with SecOC when
    ``secoc_key`` is given)."""
    choice = choose_bus(CanBusOptions.of(interface="udp_multicast"), private_group=True)
    with tempfile.TemporaryDirectory(prefix="bench-bus-") as tmp:
        extra = ["--watchdog-ms", "1000"]
        if secoc_key is not None:
            (Path(tmp) / "key.hex").write_text(secoc_key.hex() + "\n")
            (Path(tmp) / "key.hex").chmod(0o600)  # a key file others can read is refused
            extra += ["--secoc", str(Path(tmp) / "key.hex")]
        ecu = EcuProcess(choice, controller="mixed", sensors="estimated",
                         rate_hz=1.0 / period_s, log_path=Path(tmp) / "ecu.log",
                         summary_path=Path(tmp) / "ecu.json", extra_args=extra)
        try:
            ecu.wait_ready()
            bus = open_bus(choice)
            try:
                res = ping_pong(bus, count, period_s,
                                secoc=None if secoc_key is None else SecOc(secoc_key))
            finally:
                bus.shutdown()
        finally:
            ecu.stop()
    return res | {"transport": f"UDP multicast {choice.channel} on loopback (python-can)",
                  "emulated": False}


def measure_guest(count: int = 300, period_s: float = 0.02, timeout_s: float = 600.0) -> dict:
    """SocketCAN vcan0 in the QEMU guest (emulated CPU); ``{"skipped": why}`` if unavailable."""
    sys.path.insert(0, str(REPO / "tests" / "guest"))
    try:
        import qemu_guest
    except ImportError as exc:
        return {"skipped": f"guest harness not importable ({exc})"}
    ok, why = qemu_guest.qemu_available()
    if not ok:
        return {"skipped": f"no QEMU guest here: {why}"}
    with tempfile.TemporaryDirectory(prefix="bench-guest-") as tmp:
        out = Path(tmp)
        try:
            res = qemu_guest.run_project_command_in_guest(
                [sys.executable, "-m", "bench.bus_ping", "--interface",
                 "socketcan", "--channel", "vcan0", "--count", str(count), "--period",
                 str(period_s), "--json", "/run/out/rtt.json"],
                out, timeout_s=timeout_s,
                background=[["ecu-run", "--interface", "socketcan", "--channel", "vcan0",
                             "--rate", f"{1.0 / period_s:g}", "--watchdog-ms", "1000"]])
        except qemu_guest.GuestError as exc:
            return {"skipped": f"guest failed: {str(exc).splitlines()[0]}"}
        path = out / "rtt.json"
        if not path.exists():
            return {"skipped": f"the guest wrote no result (exit {res.exit_status}, "
                               f"timed out {res.timed_out})"}
        data = json.loads(path.read_text())
    return data | {"transport": "SocketCAN vcan0 in a QEMU guest (TCG: EMULATED CPU)",
                   "emulated": True, "guest_wall_s": round(res.wall_s, 1)}


def measure(count: int = 2000, guest: bool = False, guest_count: int = 300,
            say=print) -> dict:
    """Round trips per transport."""
    say(f"bus_latency: UDP multicast, {count} frames ...")
    res = {"udp_multicast": measure_udp(count)}
    say("  " + _text(res["udp_multicast"]))
    if guest:
        say(f"bus_latency: SocketCAN in the QEMU guest, {guest_count} frames (slow) ...")
        res["socketcan_guest"] = measure_guest(guest_count)
        say("  " + _text(res["socketcan_guest"]))
    return res


def _text(r: dict) -> str:
    if "skipped" in r:
        return f"skipped: {r['skipped']}"
    q = r["rtt_us"]
    return (f"{r['transport']}: round trip p50/p99/p99.9/max {q['p50']}/{q['p99']}/"
            f"{q['p999']}/{q['max']} us, {r['answered']} answered, {r['lost']} lost")


def main(argv: list[str] | None = None) -> int:
    """``bus_latency [--guest]``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=2000, help="frames over UDP multicast")
    ap.add_argument("--guest", action="store_true", help="also SocketCAN in the QEMU guest")
    ap.add_argument("--guest-count", type=int, default=300)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    res = measure(a.count, a.guest, a.guest_count)
    if a.json:
        a.json.write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
