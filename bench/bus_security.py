"""What the bus's defences cost: CMAC per frame, the round trip with SecOC off and on, and the
bench's tick under a flood against a clean run (same machine, same session).

    python -m bench.bus_security [--frames 20000] [--count 2000] [--duration 5] [--json F]

1. Per frame, in this process: encode + decode of a Sensors frame by the codec (E2E
   included), then SecOC's ``secure`` and ``verify`` (AES-128 CMAC, ``cryptography``).
2. Round trip of a Sensors frame and the real ECU's answer over UDP multicast (``ecu-run``
   spawned), SecOC off, then on (the client secures and verifies inside the timed span).
3. ``hil-run`` at 1 kHz twice on one private group: clean, and with tools/can_intruder.py
   flooding ID 0x555 for most of the run; the tick's execution time and lateness over the
   whole run and over the flood's ticks.
"""

from __future__ import annotations

import argparse
import json
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.bus_latency import measure_udp  # noqa: E402
from bench.common import REPO, env_with_repo, load_average, pct  # noqa: E402
from can_protocol import FrameCodec  # noqa: E402
from can_protocol.secoc import SecOc  # noqa: E402


def cmac_cost(frames: int = 20_000) -> dict:
    """Microseconds per frame: codec encode + decode, SecOC secure, SecOC verify."""
    tx, rx, key = FrameCodec(), FrameCodec(), bytes(range(16))
    sender, receiver = SecOc(key), SecOc(key)
    values = {"body_acc": 1.5, "wheel_acc": -20.0, "susp_defl": 0.01}
    plain = [tx.encode("Sensors", values) for _ in range(frames)]
    t0 = time.perf_counter()
    for _ in plain:
        rx.decode(tx.encode("Sensors", values))
    codec_us = (time.perf_counter() - t0) / frames * 1e6
    t0 = time.perf_counter()
    secured = [sender.secure(m) for m in plain]
    secure_us = (time.perf_counter() - t0) / frames * 1e6
    t0 = time.perf_counter()
    ok = sum(receiver.verify(m).authentic is not None for m in secured)
    verify_us = (time.perf_counter() - t0) / frames * 1e6
    return {"frames": frames, "verified": ok, "codec_encode_decode_us": round(codec_us, 2),
            "secoc_secure_us": round(secure_us, 2), "secoc_verify_us": round(verify_us, 2)}


def round_trips(count: int = 2000, pairs: int = 2) -> list[dict]:
    """The UDP round trip with SecOC off and on, alternating (the machine's load drifts)."""
    out = []
    for i in range(2 * pairs):
        secured = i % 2 == 1
        r = measure_udp(count, secoc_key=bytes(16) if secured else None)
        out.append({"secoc": secured, **r})
    return out


def _hil_run(out: Path, group: str, duration: float, flood: bool) -> dict:
    """One run, with the intruder flooding beside it when asked; its figures."""
    intruder = None
    log = out.parent / f"{out.name}-intruder.jsonl"
    if flood:
        intruder = subprocess.Popen(
            [sys.executable, str(REPO / "tools" / "can_intruder.py"), "--interface",
             "udp_multicast", "--channel", group, "--plan", "flood:1:1", "--gap", "0.5",
             "--flood-frames", "10000000", "--flood-seconds", str(duration - 1.5),
             "--log", str(log)], env=env_with_repo(), stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL)
    subprocess.run([sys.executable, "-m", "hil.cli", "--interface", "udp_multicast",
                    "--channel", group, "--road", "bump", "--duration", str(duration),
                    "--compare", "none", "--no-plots", "--quiet", "--out", str(out)],
                   env=env_with_repo(), cwd=REPO, capture_output=True, timeout=300)
    if intruder is not None:
        intruder.wait(60)
    s = json.loads((out / "summary.json").read_text())
    timing = np.load(out / "timing.npz")
    res = {"overruns": s["realtime"]["overruns"], "exec_us": s["realtime"]["exec_us"],
           "lateness_us": s["realtime"]["lateness_us"],
           "failsafe_ticks": s["can"]["failsafe_ticks"],
           "socket_drops": s["can"]["receive"]["socket_drops"],
           "budget_hits": s["can"]["receive"]["budget_hits"]}
    if flood:
        sys.path.insert(0, str(REPO / "tools"))
        import attack_check

        start, end = attack_check.flood_window(log)
        at = np.array(attack_check.tick_wall_times(out))
        during = (at >= start) & (at <= end)
        ex, la = timing["exec_ns"][during] / 1e3, timing["lateness_ns"][during] / 1e3
        res["flood"] = {"frames": json.loads(log.read_text().splitlines()[-1])["summary"][
            "flood"], "seconds": round(end - start, 2), "ticks": int(during.sum()),
            "exec_us_p50_p99_max": [round(float(v), 1) for v in [*pct(ex, (50, 99)), ex.max()]],
            "lateness_us_p50_p99_max": [round(float(v), 1) for v in [*pct(la, (50, 99)),
                                                                     la.max()]],
            "bench_read": s["can"]["rejected"]["foreign_ids"].get("0x555", 0)}
    return res


def flood_vs_clean(duration: float = 5.0) -> dict:
    """A clean run and a flooded one, one after the other."""
    group = f"239.74.{random.randint(1, 254)}.{random.randint(1, 254)}"
    with tempfile.TemporaryDirectory(prefix="bench-flood-") as tmp:
        clean = _hil_run(Path(tmp) / "clean", group, duration, flood=False)
        flooded = _hil_run(Path(tmp) / "flood", group, duration, flood=True)
    return {"duration_s": duration, "clean": clean, "flood": flooded}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=20_000, help="frames for the CMAC cost")
    ap.add_argument("--count", type=int, default=2000, help="round trips per case")
    ap.add_argument("--duration", type=float, default=5.0, help="seconds per hil-run")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    res = {"load_average_start": [round(v, 2) for v in load_average()]}
    res["cmac"] = cmac_cost(a.frames)
    print(f"per frame: codec encode+decode {res['cmac']['codec_encode_decode_us']} us, "
          f"SecOC secure {res['cmac']['secoc_secure_us']} us, verify "
          f"{res['cmac']['secoc_verify_us']} us")
    res["round_trip"] = round_trips(a.count)
    for r in res["round_trip"]:
        q = r["rtt_us"]
        print(f"round trip SecOC {'on ' if r['secoc'] else 'off'}: min/p50/p99/max {q['min']}/"
              f"{q['p50']}/{q['p99']}/{q['max']} us, {r['answered']} of {r['count']} answered")
    res["flood_vs_clean"] = flood_vs_clean(a.duration)
    for name in ("clean", "flood"):
        r = res["flood_vs_clean"][name]
        print(f"{name}: exec p50/p99/max {r['exec_us']['p50']}/{r['exec_us']['p99']}/"
              f"{r['exec_us']['max']} us, lateness p99/max {r['lateness_us']['p99']}/"
              f"{r['lateness_us']['max']} us, overruns {r['overruns']}, failsafe ticks "
              f"{r['failsafe_ticks']}")
    f = res["flood_vs_clean"]["flood"]["flood"]
    print(f"during the flood ({f['frames']} frames in {f['seconds']} s, {f['ticks']} ticks): "
          f"exec p50/p99/max {f['exec_us_p50_p99_max']} us, lateness p50/p99/max "
          f"{f['lateness_us_p50_p99_max']} us, read in the tick {f['bench_read']}")
    res["load_average_end"] = [round(v, 2) for v in load_average()]
    if a.json:
        a.json.write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
