"""Run every benchmark and regenerate ``docs/benchmarks.md`` (tables and figures).

    python -m bench.run_all            # full: 60 s per real-time run, 10 min soak (~30 min)
    python -m bench.run_all --quick    # short: 5 s per run, 30 s soak (~3 min)
    python -m bench.run_all --from-json bench/results/latest.json   # re-render only

Real-time figures depend on what else runs on the machine: ``--wait-calm S`` waits up to S
seconds before each real-time run until no other bench, ECU, QEMU or pytest process runs
and the 1-minute load average is below ``--calm`` (0.7); every row records what it saw.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from bench import (
    bus_latency,
    cli_startup,
    fmu_cost,
    offline_breakdown,
    offline_process,
    peers,
    platform_latency,
    realtime_quality,
    soak,
    wakeup_cost,
)
from bench.common import REPO, load_average, machine_info, steal_percent, wait_for_calm
from bench.report import PARTS as PART_RESULTS
from bench.report import RUN_LOG_NAME, render, render_run_log
from hil.loop.scheduler import OVERRUN_STRATEGIES

PARTS = tuple(PART_RESULTS)
RESULTS = REPO / "bench" / "results" / "latest.json"


def sizes(quick: bool) -> dict:
    """Durations and counts of the full and the quick version."""
    if quick:
        return {"rt_s": 5.0, "peers_s": 5.0, "offline_s": 30.0, "soak_s": 30.0, "bus": 1000,
                "guest": 100, "fmu_steps": 5000, "fmpy_steps": 2000, "breakdown_steps": 5000,
                "process_s": 10.0,
                "platform_s": 5.0, "startup_repeats": 5}
    return {"rt_s": 60.0, "peers_s": 60.0, "offline_s": 60.0, "soak_s": 600.0, "bus": 5000,
            "guest": 300, "fmu_steps": 20000, "fmpy_steps": 5000, "breakdown_steps": 20000,
            "process_s": 60.0,
            "platform_s": 60.0, "startup_repeats": 9}


def run(parts: tuple[str, ...], quick: bool, rates: list[float], guest: bool,
        calm: float, wait_calm_s: float, say=print, hogs: tuple[bool, ...] = (False, True),
        strategies: tuple[str, ...] = OVERRUN_STRATEGIES) -> dict:
    """Run the chosen parts (the real-time runs with each overrun strategy); the results
    dict."""
    z = sizes(quick)
    info = machine_info()
    info["steal_percent"] = steal_percent()
    res: dict = {"machine": info, "mode": "quick" if quick else "full", "sizes": z}

    def calm_wait() -> dict | None:
        return wait_for_calm(calm, wait_calm_s, say=say) if wait_calm_s > 0 else None

    if "fmu" in parts:
        say("fmu_cost ...")
        res["fmu_cost"] = fmu_cost.measure(z["fmu_steps"], z["fmpy_steps"])
    if "breakdown" in parts:
        say("offline_breakdown ...")
        res["offline_breakdown"] = offline_breakdown.measure(z["breakdown_steps"])
    if "process" in parts:
        res["offline_process"] = offline_process.measure(z["process_s"], say=say)
    if "platform" in parts:
        res["platform_calm"] = calm_wait()
        say("platform_latency ...")
        res["platform_latency"] = platform_latency.measure(1000.0, z["platform_s"])
    if "realtime" in parts:
        res["realtime_quality"] = realtime_quality.measure(rates, z["rt_s"], hogs,
                                                           before_run=calm_wait, say=say,
                                                           strategies=strategies)
    if "peers" in parts:
        res["peers"] = peers.measure(1000.0, z["peers_s"], z["offline_s"],
                                     before_run=calm_wait, say=say)
    if "bus" in parts:
        res["bus_latency_calm"] = calm_wait()
        res["bus_latency"] = bus_latency.measure(z["bus"], guest, z["guest"], say=say)
        say("wakeup_cost ...")
        res["wakeup_cost"] = wakeup_cost.measure(z["bus"], 500.0)
    if "soak" in parts:
        res["soak_calm"] = calm_wait()
        res["soak"] = soak.measure(z["soak_s"], say=say)
    if "startup" in parts:
        say("cli_startup ...")
        res["cli_startup"] = cli_startup.measure(z.get("startup_repeats", 9))
    res["load_average_end"] = [round(v, 2) for v in load_average()]
    return res


def _keep_guest_row(old: dict, new: dict) -> None:
    """A bus part run again without ``--guest`` keeps the guest's round trip of ``old``."""
    guest = (old.get("bus_latency") or {}).get("socketcan_guest")
    if guest is not None and "bus_latency" in new:
        new["bus_latency"].setdefault("socketcan_guest", guest)


def write(res: dict, doc: Path, results: Path | None, log_dir: Path) -> None:
    """Write the results JSON, the Markdown page with its figures and the run log (in
    ``log_dir``)."""
    if results is not None:
        results.parent.mkdir(parents=True, exist_ok=True)
        results.write_text(json.dumps(res, indent=1))
    img = doc.parent / "img"
    img.mkdir(parents=True, exist_ok=True)
    doc.write_text(render(res, img))
    log_dir.mkdir(parents=True, exist_ok=True)
    (log_dir / RUN_LOG_NAME).write_text(render_run_log(res))


def main(argv: list[str] | None = None) -> int:
    """Run the benchmarks (or re-render saved results) and write the page."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short version (a few minutes)")
    ap.add_argument("--only", default=",".join(PARTS),
                    help=f"comma-separated parts of {','.join(PARTS)}")
    ap.add_argument("--rates", default="1000,2000,5000,10000", help="loop rates [Hz]")
    ap.add_argument("--hog", choices=("both", "off"), default="both",
                    help="real-time runs with a CPU hog as well (both, default) or not (off)")
    ap.add_argument("--overrun-strategies", default=",".join(OVERRUN_STRATEGIES),
                    help="real-time runs with each of these hil-run --overrun-strategy values, "
                         f"back to back at each rate (default {','.join(OVERRUN_STRATEGIES)})")
    ap.add_argument("--guest", action="store_true",
                    help="also the SocketCAN round trip in the QEMU guest (slow)")
    ap.add_argument("--calm", type=float, default=0.7, help="load average deemed calm")
    ap.add_argument("--wait-calm", type=float, default=0.0, metavar="S",
                    help="wait up to S seconds for a calm machine before real-time parts")
    ap.add_argument("--doc", type=Path, default=REPO / "docs" / "benchmarks.md")
    ap.add_argument("--results", type=Path, default=RESULTS, help="results JSON to write")
    ap.add_argument("--from-json", type=Path, help="re-render these results, run nothing")
    ap.add_argument("--merge", action="store_true",
                    help="keep the parts of --results not run now (run some parts again)")
    a = ap.parse_args(argv)
    if a.from_json:
        res = json.loads(a.from_json.read_text())
        write(res, a.doc, None, a.from_json.parent)
        print(f"wrote {a.doc} and {a.from_json.parent / RUN_LOG_NAME}")
        return 0
    parts = tuple(p for p in a.only.split(",") if p)
    bad = [p for p in parts if p not in PARTS]
    if bad:
        ap.error(f"unknown part(s) {', '.join(bad)}; choose from {', '.join(PARTS)}")
    rates = [float(r) for r in a.rates.split(",") if r]
    strategies = tuple(s for s in a.overrun_strategies.split(",") if s)
    if not strategies or any(s not in OVERRUN_STRATEGIES for s in strategies):
        ap.error(f"--overrun-strategies: choose from {', '.join(OVERRUN_STRATEGIES)}")
    res = run(parts, a.quick, rates, a.guest, a.calm, a.wait_calm,
              hogs=(False,) if a.hog == "off" else (False, True), strategies=strategies)
    res["command"] = "python -m bench.run_all" + (" --quick" if a.quick else "") + (
        " --guest" if a.guest else "") + (" --hog off" if a.hog == "off" else "") + "".join(
        f" --{opt.replace('_', '-')} {getattr(a, opt)}" for opt in ("rates", "overrun_strategies")
        if getattr(a, opt) != ap.get_default(opt))
    if a.merge and a.results.exists():
        old = json.loads(a.results.read_text())
        keep = ("machine", "mode", "sizes", "command")
        _keep_guest_row(old, res)
        old.update({k: v for k, v in res.items() if k not in keep})
        old.setdefault("reruns", []).append({"parts": list(parts), "machine": res["machine"],
                                             "command": res["command"] + " --only "
                                             + ",".join(parts) + " --merge"})
        res = old
    write(res, a.doc, a.results, a.results.parent)
    print(f"wrote {a.doc}, {a.results} and {a.results.parent / RUN_LOG_NAME}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
