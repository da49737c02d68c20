"""Soak: a long real-time run at 1 kHz; memory growth and frames lost on the bus.

    python -m bench.soak [--duration 600] [--rate 1000]

Resident memory (``/proc/<pid>/statm``) of the bench and the ECU process is sampled every
second; growth is the sample ``duration`` after the ECU appeared (or its last, if earlier)
minus the sample ``settle_s`` after it appeared: start-up allocations and the end of the run
(the bench writes ``channels.mf4`` from its in-memory rows while the ECU still lives) are
excluded; the bench's peak over its whole life is reported beside. Goal: < 10 MB each.
Frames: what each side sent against what the other read (received through E2E, or refused
before it and counted, e.g. the ECU's ``stale_input``; summary.json and the ECU's own
counters), and the E2E counters' lost frames (gaps in the rolling counter). Goal: none lost (see
:func:`frames_ok` for the frames the ECU sends after the bench has stopped listening).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from bench.common import ProcTrack, load_average, run_hil
from bench.realtime_quality import hil_args
from can_protocol.reception import BEFORE_E2E

GOAL_GROWTH_MB = 10.0


def growth_mb(track: ProcTrack, t_from: float, t_to: float) -> dict | None:
    """RSS at ``t_from`` and at ``t_to`` [s of the sampler], growth and slope [MB, MB/min]."""
    t = np.asarray(track.t)
    rss = np.asarray(track.rss, float) / 1e6
    sel = (t >= t_from) & (t <= t_to)
    if np.count_nonzero(sel) < 2:
        return None
    ts, rs = t[sel], rss[sel]
    slope = float(np.polyfit(ts - ts[0], rs, 1)[0]) * 60.0 if ts.size > 2 else float("nan")
    return {"at_start_mb": round(float(rs[0]), 2), "at_end_mb": round(float(rs[-1]), 2),
            "growth_mb": round(float(rs[-1] - rs[0]), 2), "slope_mb_per_min": round(slope, 3),
            "window_s": round(float(ts[-1] - ts[0]), 1), "samples": int(ts.size)}


def _refused(rejected: dict, msg: str) -> tuple[int, int]:
    """Frames of ``msg`` a node read and refused: (before its E2E check, e.g. the ECU's
    ``stale_input``, which are not in ``rx``; of any kind). A refused frame moves no E2E
    counter on, so the next one accepted shows a gap: each refusal explains one E2E loss."""
    kinds = ((rejected or {}).get("by_message") or {}).get(msg) or {}
    early = sum(n for kind, n in kinds.items() if kind in BEFORE_E2E)
    return early, sum(kinds.values())


def frame_balance(summary: dict) -> dict:
    """Frames sent by one side against frames read by the other (received through E2E, or
    refused before it), and E2E losses (counter gaps, which a refused frame also leaves)."""
    can_part = summary.get("can") or {}
    e2e = can_part.get("e2e") or {}
    ecu = summary.get("ecu") if isinstance(summary.get("ecu"), dict) else {}
    ecu_c = (ecu or {}).get("counters") or {}
    bench = (e2e, can_part.get("rejected"))  # (E2E counters, refusals) of each node
    ecu_node = (ecu_c, (ecu or {}).get("rejected"))

    def get(d: dict, msg: str, key: str) -> int | None:
        return (d.get(msg) or {}).get(key)

    out = {}
    for msg, (tx_side, _), (rx_side, rx_refused) in (
            ("Sensors", bench, ecu_node), ("CurrentCommand", ecu_node, bench),
            ("BenchStatus", bench, ecu_node), ("EcuStatus", ecu_node, bench)):
        tx, rx = get(tx_side, msg, "tx"), get(rx_side, msg, "rx")
        early, refused = _refused(rx_refused, msg)
        out[msg] = {"sent": tx, "received": rx, "refused_before_e2e": early,
                    "refused": refused,
                    "missing": None if tx is None or rx is None else tx - rx - early,
                    "e2e_lost": get(rx_side, msg, "lost_frames"),
                    "e2e_wrong_crc": get(rx_side, msg, "wrong_crc")}
    return out


def frames_ok(frames: dict, failsafe_commands: int | None) -> bool:
    """No E2E counter gap on either side beyond the frames it refused (and counted), every
    bench frame read by the ECU, and no more commands missing than the ECU sent in failsafe: once
    the bench stops listening at the end, the ECU's watchdog trips and it sends failsafe
    commands (100 Hz) and status frames (10 Hz) that nobody receives any more."""
    if any((f["e2e_lost"] or 0) > f["refused"] for f in frames.values()):
        return False
    for msg in ("Sensors", "BenchStatus"):
        if frames[msg]["missing"] not in (0, None):
            return False
    missing = frames["CurrentCommand"]["missing"] or 0
    return 0 <= missing <= (failsafe_commands or 0)


def measure(duration: float = 600.0, rate: float = 1000.0, settle_s: float = 5.0,
            workdir: Path | None = None, damper: str = "mr", say=print) -> dict:
    """One long ``hil-run``; memory growth per process and the frame balance."""
    tmp = None
    if workdir is None:
        tmp = tempfile.TemporaryDirectory(prefix="bench-soak-")
        workdir = Path(tmp.name)
    la = load_average()
    say(f"soak: {duration:g} s at {rate:g} Hz ...")
    try:
        run = run_hil(hil_args(rate, duration, False, damper, "estimated"),
                      Path(workdir) / "soak", timeout_s=duration * 2 + 180,
                      sample_period_s=1.0)
    finally:
        if tmp is not None:
            tmp.cleanup()
    s = run.summary
    ecus = run.sampler.by_role("ecu")
    benches = run.sampler.by_role("bench")
    res: dict = {"duration_s": duration, "rate_hz": rate, "status": s.get("status"),
                 "load_before": [round(v, 2) for v in la]}
    if ecus and benches:
        e = ecus[0]
        t_from, t_to = e.t[0] + settle_s, min(e.t[-1], e.t[0] + duration)
        res["memory"] = {"bench": growth_mb(benches[0], t_from, t_to),
                         "ecu": growth_mb(e, t_from, t_to)}
        res["bench_peak_mb"] = round(max(benches[0].rss) / 1e6, 2)
    rt = s.get("realtime") or {}
    res["realtime"] = {k: rt.get(k) for k in ("ticks", "overruns", "overruns_per_10k",
                                              "lateness_us")}
    res["frames"] = frame_balance(s)
    ecu = s.get("ecu") if isinstance(s.get("ecu"), dict) else {}
    can_part = s.get("can") or {}
    res["ecu_failsafe_commands"] = (ecu or {}).get("failsafe_commands")
    res["bench_watchdog_trips"] = can_part.get("watchdog_trips")
    mem = res.get("memory") or {}
    res["goal_memory_met"] = bool(mem) and all(
        m is not None and m["growth_mb"] < GOAL_GROWTH_MB for m in mem.values())
    res["goal_frames_met"] = frames_ok(res["frames"], res["ecu_failsafe_commands"])
    for name, m in mem.items():
        if m:
            say(f"  {name}: RSS {m['at_start_mb']} -> {m['at_end_mb']} MB "
                f"(growth {m['growth_mb']} MB, {m['slope_mb_per_min']} MB/min over "
                f"{m['window_s']} s)")
    if "bench_peak_mb" in res:
        say(f"  bench: peak RSS {res['bench_peak_mb']} MB (the end of the run included)")
    for msg, f in res["frames"].items():
        say(f"  {msg}: sent {f['sent']}, received {f['received']}, refused before E2E "
            f"{f['refused_before_e2e']}, missing {f['missing']}, E2E lost {f['e2e_lost']} "
            f"(refused in all {f['refused']})")
    say(f"  ECU failsafe commands (sent once the bench stopped): {res['ecu_failsafe_commands']}"
        f"; bench watchdog trips {res['bench_watchdog_trips']}")
    say(f"  memory goal (< {GOAL_GROWTH_MB:g} MB): {'met' if res['goal_memory_met'] else 'NOT met'}"
        f"; no frame lost: {'met' if res['goal_frames_met'] else 'NOT met'}")
    return res


def main(argv: list[str] | None = None) -> int:
    """Run the soak and print memory growth and the frame balance."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=600.0, help="seconds (default 600)")
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--settle", type=float, default=5.0,
                    help="seconds after the ECU starts before the baseline sample")
    ap.add_argument("--workdir", type=Path)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    res = measure(a.duration, a.rate, a.settle, a.workdir)
    if a.json:
        a.json.write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
