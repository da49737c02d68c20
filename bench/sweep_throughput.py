"""Sweep throughput: runs per second with 1 and 2 local Dask workers on the same sweep, the
sweep machinery's per-run overhead against the run itself, plant reuse, a 1,000-run sweep.

    python -m bench.sweep_throughput [--seeds 12] [--duration 2] [--big 1000] [--json PATH]

The sweep is 4 controllers x 2 roads (bump, ISO 8608 class C) x ``--seeds`` seeds of
``--duration`` s each, offline, MR damper, estimated sensors. Figures, all measured here:

- serial: the same runs one after the other in this process (``sweep.worker.run_task``, the
  function a worker calls, plants reused): the run itself, with no Dask.
- plant reuse: the same runs in this process with and without the pool (per-run time).
- 1 and 2 workers: ``run_sweep`` on a local cluster; wall time from the first submission to
  the last stored result (the cluster's start and stop apart), runs/s, and the overhead
  ``(workers x wall - sum of the runs' own times) / sum of the runs' own times``.
- ``--big N``: an N-run sweep on 2 workers (seeds added to the same grid), its wall time.
- the machinery's ceiling: 96 runs of 10 ticks on 2 workers, where the runs cost little and
  the scheduler and the client (which stores every result) set the pace.
- default-length roads: one run of each road at its default duration in this process, and
  the 1,000-run wall time that gives at the measured 2-worker throughput.
"""

from __future__ import annotations

import argparse
import io
import json
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from bench.common import foreign_benches, load_average, machine_info, wait_for_calm
from hil.cli.sweep import CommandLineRuns
from hil.config import RunConfig
from hil.plant.reuse import PlantPool, reusing_plants
from hil.run import execute
from sweep.plan import SweepPlan, plan_sweep
from sweep.runner import run_sweep
from sweep.spec import read_sweep
from sweep.store import RunStore
from sweep.worker import RunTask, run_task

CONTROLLERS = ("passive", "mixed", "sh-add", "skyhook")
ROADS = ("bump", "iso8608")


def sweep_plan(folder: Path, seeds: int, duration: float) -> SweepPlan:
    """The benchmark's sweep: 4 controllers x 2 roads x ``seeds`` seeds."""
    text = (f"[grid]\ncontroller = {list(CONTROLLERS)}\nroad = {list(ROADS)}\n"
            f"seed = {list(range(seeds))}\n[fixed]\nduration = {duration!r}\n").replace("'", '"')
    path = folder / f"sweep_{seeds}.toml"
    path.write_text(text)
    return plan_sweep(read_sweep(path, CommandLineRuns().options), CommandLineRuns())


def serial(plan: SweepPlan) -> dict:
    """The runs one after the other in this process, as a worker runs them."""
    t0 = time.perf_counter()
    run_s = [run_task(RunTask(r.key, r.config, r.files), plan.assets)["run_s"]
             for r in plan.runs]
    wall = time.perf_counter() - t0
    return {"runs": len(run_s), "wall_s": round(wall, 3),
            "runs_per_s": round(len(run_s) / wall, 2), "run_ms_mean": _ms(sum(run_s) / len(run_s))}


def _ms(seconds: float) -> float:
    return round(seconds * 1e3, 2)


def plant_reuse(plan: SweepPlan, folder: Path) -> dict:
    """Per-run time of ``execute`` in this process with the plant pool and without."""
    out = {}
    for label, reuse in (("reused", True), ("opened per run", False)):
        pool = PlantPool()
        t0 = time.perf_counter()
        for i, run in enumerate(plan.runs):
            config = _local(run.config, folder / f"{label[:3]}_{i}")
            if reuse:
                with reusing_plants(pool):
                    execute(config, say=lambda _line: None)
            else:
                execute(config, say=lambda _line: None)
        out[label] = _ms((time.perf_counter() - t0) / len(plan.runs))
        pool.close()
    out["saved_percent"] = round(100 * (1 - out["reused"] / out["opened per run"]), 1)
    return out


def _local(config: RunConfig, folder: Path) -> RunConfig:
    return replace(config, out=folder)


def on_cluster(plan: SweepPlan, folder: Path, workers: int) -> dict:
    """``run_sweep`` of ``plan`` on a local cluster of ``workers`` processes."""
    t0 = time.perf_counter()
    result = run_sweep(plan, folder, workers=workers, say=lambda _line: None,
                       stream=io.StringIO())
    total = time.perf_counter() - t0
    own = sum(r["run_s"] for r in result.rows)
    in_task, idle = _task_times([s["sweep"] for s in RunStore(folder).stored().values()])
    return {"workers": workers, "runs": result.ran, "failed": result.failed,
            "in_task_ms_per_run": _ms(in_task / result.ran),
            "worker_idle_ms_per_run": _ms(idle / result.ran),
            "wall_s": round(result.wall_s, 3), "runs_per_s": round(result.runs_per_s, 2),
            "start_and_stop_s": round(total - result.wall_s, 2),
            "run_ms_mean": _ms(own / result.ran),
            "overhead_percent": round(100 * (workers * result.wall_s - own) / own, 1),
            "overhead_ms_per_run": _ms((workers * result.wall_s - own) / result.ran),
            "store_ms_per_result": round(result.store_ms_per_result, 2)}


def _task_times(tasks: list[dict]) -> tuple[float, float]:
    """Time in the tasks beside the runs themselves, and time the workers waited between
    tasks (from the tasks' start and end) [s]."""
    in_task = sum(t["task_s"][1] - t["task_s"][0] - t["run_s"] for t in tasks)
    idle = 0.0
    for worker in {t["worker"] for t in tasks}:
        spans = sorted(t["task_s"] for t in tasks if t["worker"] == worker)
        idle += sum(max(0.0, b[0] - a[1]) for a, b in zip(spans, spans[1:], strict=False))
    return in_task, idle


def default_lengths(folder: Path) -> dict:
    """One mixed-control run of each road at its default duration, in this process [s]."""
    out = {}
    for road in ROADS:
        config = RunConfig(road=road, offline=True, compare=None, plots=False, quiet=True,
                           out=folder / f"default_{road}")
        t0 = time.perf_counter()
        summary = execute(config, say=lambda _line: None)
        out[road] = {"duration_s": summary["duration_s"],
                     "run_s": round(time.perf_counter() - t0, 3)}
    return out


def measure(seeds: int, duration: float, big: int | None, say=print,
            ceiling: bool = True, default_roads: bool = True) -> dict:
    """Every figure of the module docstring (``ceiling`` and ``default_roads``: those
    parts too)."""
    res: dict = {"machine": machine_info(), "seeds": seeds, "duration_s": duration,
                 "foreign_processes_start": len(foreign_benches())}
    with tempfile.TemporaryDirectory(prefix="sweep-bench-") as tmp:
        folder = Path(tmp)
        plan = sweep_plan(folder, seeds, duration)
        res["runs"] = len(plan.runs)
        say(f"{len(plan.runs)} runs of {duration:g} s: serial ...")
        res["serial"] = serial(plan)
        say("plant reuse ...")
        res["plant_reuse_ms_per_run"] = plant_reuse(plan, folder / "reuse")
        for n in (1, 2):
            say(f"{n} worker(s) ...")
            res[f"workers_{n}"] = on_cluster(plan, folder / f"w{n}", n)
        res["speedup_2_vs_1"] = round(res["workers_2"]["runs_per_s"]
                                      / res["workers_1"]["runs_per_s"], 2)
        if big:
            n_seeds = -(-big // (len(CONTROLLERS) * len(ROADS)))
            big_plan = sweep_plan(folder, n_seeds, duration)
            say(f"{len(big_plan.runs)}-run sweep on 2 workers ...")
            res["big"] = on_cluster(big_plan, folder / "big", 2)
        if ceiling:
            say("the machinery's ceiling: 10-tick runs on 2 workers ...")
            res["ceiling"] = on_cluster(sweep_plan(folder, 12, 0.01), folder / "ceiling", 2)
        if default_roads:
            res["default_length_runs"] = default_lengths(folder)
    if default_roads:
        per_run = sum(r["run_s"] for r in res["default_length_runs"].values()) / len(ROADS)
        busy = res["workers_2"]["runs_per_s"] * res["workers_2"]["run_ms_mean"] / 1e3
        res["extrapolated_1000_default_length_s"] = round(1000 * per_run / busy, 0)
    res["load_average_end"] = [round(v, 2) for v in load_average()]
    res["foreign_processes_end"] = len(foreign_benches())
    return res


def report(res: dict) -> str:
    """The figures as text."""
    w1, w2, s = res["workers_1"], res["workers_2"], res["serial"]
    lines = [f"{res['runs']} runs of {res['duration_s']:g} s ({res['machine']['date_utc']}, "
             f"{res['machine']['cores']} cores, load at end {res['load_average_end']})",
             f"serial in one process: {s['runs_per_s']} runs/s, {s['run_ms_mean']} ms per run",
             f"plant reuse: {res['plant_reuse_ms_per_run']}"]
    for w in (w1, w2):
        lines.append(f"{w['workers']} worker(s): {w['runs_per_s']} runs/s, wall {w['wall_s']} s"
                     f" (+{w['start_and_stop_s']} s cluster start/stop), run {w['run_ms_mean']}"
                     f" ms, overhead {w['overhead_percent']} % ({w['overhead_ms_per_run']} ms "
                     f"per run: {w['in_task_ms_per_run']} ms in the task beside the run, "
                     f"{w['worker_idle_ms_per_run']} ms idle between tasks)")
    lines.append(f"speed-up 2 vs 1 workers: {res['speedup_2_vs_1']}x")
    if "big" in res:
        b = res["big"]
        lines.append(f"{b['runs']}-run sweep on 2 workers: wall {b['wall_s']} s, "
                     f"{b['runs_per_s']} runs/s, overhead {b['overhead_percent']} %")
    if "ceiling" in res:
        c = res["ceiling"]
        lines.append(f"ceiling (runs of 10 ticks, {c['run_ms_mean']} ms each) on 2 workers: "
                     f"{c['runs_per_s']} runs/s; the client stores a result in "
                     f"{c['store_ms_per_result']} ms")
    if "default_length_runs" in res:
        lines.append(f"default-length roads: {res['default_length_runs']}; 1,000 such runs "
                     f"on 2 workers: ~{res['extrapolated_1000_default_length_s']:.0f} s "
                     "(extrapolated)")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=12, help="seeds per controller and road")
    parser.add_argument("--duration", type=float, default=2.0, help="road duration [s]")
    parser.add_argument("--big", type=int, default=1000, help="runs of the big sweep (0: none)")
    parser.add_argument("--json", type=Path, help="also write the figures here")
    parser.add_argument("--wait-calm", type=float, default=0.0, metavar="S",
                        help="wait up to S s for a calm machine first (load < --calm, no "
                             "other bench or test process)")
    parser.add_argument("--calm", type=float, default=0.7, help="1-minute load for calm")
    args = parser.parse_args(argv)
    calm = wait_for_calm(args.calm, args.wait_calm) if args.wait_calm > 0 else None
    res = measure(args.seeds, args.duration, args.big or None)
    res["calm_before"] = calm
    print(report(res))
    if args.json:
        args.json.write_text(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
