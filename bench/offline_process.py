"""The offline closed loop against ``fmpy.simulate_fmu``, each as a whole process.

    python -m bench.offline_process [--duration 60] [--repeats 3]

Three processes, one after the other, best of ``--repeats`` wall times each (start-up, imports,
FMU loading and the run folder included, as a user waits for them):

- ``hil-run --offline``: plant + estimation + mixed law + inverse MR model, a class C
  ISO 8608 road, 1 ms steps, the run folder written, no plots, no passive baseline;
- ``fmpy.simulate_fmu`` of the same FMU open loop (MR damper), an output every step;
- ``hil-run --offline --offline-loop python``: the same run with the Python ticks (the
  compiled ticks are hil-run's default where they apply).

The ratio is simulate_fmu's wall time over ours (>= 1: the goal of issue 15 met). Both are
measured back to back in this session, with the load averages before each; so is a third
process that only imports what an offline run imports (its floor before the first step).
Every process finds its modules compiled, as an installed package has them: bytecode goes to
a temporary ``PYTHONPYCACHEPREFIX`` (whatever ``PYTHONDONTWRITEBYTECODE`` says), filled by one
untimed run of each command first.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.common import REPO, BenchError, env_with_repo, load_average
from bench.offline_breakdown import STEP_S
from bench.peer_workers import DAMPER_MR, OUTPUTS, _fmu

#: A process that runs fmpy.simulate_fmu on the FMU given as argv[1] for argv[2] seconds.
SIMULATE_FMU_SCRIPT = (
    "import sys, fmpy\n"
    "res = fmpy.simulate_fmu(sys.argv[1], stop_time=float(sys.argv[2]), "
    f"output_interval={STEP_S!r}, start_values={{'damper_mode': {DAMPER_MR}}}, "
    f"output={list(OUTPUTS)!r})\n"
    "print(res.size)\n"
)


def hil_command(duration: float, out: Path, loop: str = "auto") -> list[str]:
    """The ``hil-run --offline`` command line of one run of duration [s] into ``out``, its
    ticks compiled where they apply (``loop`` auto, hil-run's default) or in Python."""
    return [sys.executable, "-m", "hil.cli", "--offline", "--road", "iso8608",
            "--road-class", "C", "--duration", f"{duration:g}", "--no-plots",
            "--compare", "none", "--quiet", "--offline-loop", loop, "--out", str(out)]


#: What every offline run imports before it steps (the road and the comfort metrics need
#: scipy.signal, channels.mf4 needs asammdf): the process floor of ``hil-run --offline``.
IMPORT_FLOOR_CODE = "import hil.cli.run, scipy.signal, asammdf"


def import_floor_command() -> list[str]:
    """The command line of a process that only imports what an offline run imports."""
    return [sys.executable, "-c", IMPORT_FLOOR_CODE]


def simulate_fmu_command(duration: float) -> list[str]:
    """The command line of one ``fmpy.simulate_fmu`` process of duration [s]."""
    return [sys.executable, "-c", SIMULATE_FMU_SCRIPT, str(_fmu()), f"{duration:g}"]


def bytecode_env(cache: Path) -> dict[str, str]:
    """The environment of a measured process: the repository on PYTHONPATH, bytecode written
    to and read from ``cache`` (never into the source tree)."""
    env = env_with_repo()
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    env["PYTHONPYCACHEPREFIX"] = str(cache)
    return env


def time_process(cmd: list[str], timeout_s: float, env: dict[str, str]) -> float:
    """Wall time [s] of one process from start to exit (raises BenchError if it fails)."""
    t = time.perf_counter()
    p = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True,
                       timeout=timeout_s)
    wall = time.perf_counter() - t
    if p.returncode != 0:
        tail = (p.stderr or p.stdout).strip().splitlines()[-1:] or ["no output"]
        raise BenchError(f"{cmd[2]} ... failed (exit {p.returncode}): {tail[0]}")
    return wall


def best_wall(make_cmd, repeats: int, timeout_s: float, env: dict[str, str]) -> dict:
    """Best and all wall times [s] of ``repeats`` processes ``make_cmd(i)``, with the
    1-minute load average before each, after one untimed ``make_cmd(-1)`` (it compiles)."""
    time_process(make_cmd(-1), timeout_s, env)
    walls, loads = [], []
    for i in range(max(1, repeats)):
        loads.append(round(load_average()[0], 2))
        walls.append(round(time_process(make_cmd(i), timeout_s, env), 4))
    return {"wall_s": min(walls), "all_wall_s": walls, "load_before": loads}


def measure(duration: float = 60.0, repeats: int = 3, say=print) -> dict:
    """Both whole processes over duration [s] of simulated time, best of ``repeats``."""
    steps = int(round(duration / STEP_S))
    timeout_s = 20 * duration + 120
    _fmu()  # built (and cached) before any timing
    say(f"offline_process: {duration:g} s at 1 ms, best of {repeats} ...")
    res: dict = {"duration_s": duration, "steps": steps, "repeats": repeats,
                 "bytecode_cached": True,
                 "load_average_start": [round(v, 2) for v in load_average()]}
    with tempfile.TemporaryDirectory(prefix="bench-offline-") as tmp:
        env = bytecode_env(Path(tmp) / "pycache")
        ours = best_wall(lambda i: hil_command(duration, Path(tmp) / f"run{i}"), repeats,
                         timeout_s, env)
        theirs = best_wall(lambda i: simulate_fmu_command(duration), repeats, timeout_s, env)
        python = best_wall(lambda i: hil_command(duration, Path(tmp) / f"py{i}", "python"),
                           repeats, timeout_s, env)
        floor = best_wall(lambda i: import_floor_command(), repeats, timeout_s, env)
    for r in (ours, theirs, python):
        r["steps_per_s"] = round(steps / r["wall_s"], 1)
    res["hil-run --offline (closed loop, whole process)"] = ours
    res["hil-run --offline --offline-loop python (the reference ticks)"] = python
    res["fmpy.simulate_fmu (open loop, whole process)"] = theirs
    res[f"imports only: python -c '{IMPORT_FLOOR_CODE}'"] = floor
    res["ours minus imports, per step [us]"] = round(
        (ours["wall_s"] - floor["wall_s"]) / steps * 1e6, 2)
    res["ratio simulate_fmu wall / ours"] = round(theirs["wall_s"] / ours["wall_s"], 3)
    res["goal_met"] = ours["wall_s"] <= theirs["wall_s"]
    res["load_average_end"] = [round(v, 2) for v in load_average()]
    return res


def main(argv: list[str] | None = None) -> int:
    """Print both wall times, steps/s, the ratio and the load averages."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0, help="simulated time [s]")
    ap.add_argument("--repeats", type=int, default=3, help="processes each (best kept)")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    res = measure(a.duration, a.repeats)
    for label, r in res.items():
        if isinstance(r, dict):
            rate = f"{r['steps_per_s']:10.1f} steps/s" if "steps_per_s" in r else " " * 18
            print(f"{r['wall_s']:8.3f} s  {rate}  {label}  (all {r['all_wall_s']}, "
                  f"load before {r['load_before']})")
    print(f"ours minus the imports: {res['ours minus imports, per step [us]']} us per step")
    print(f"ratio simulate_fmu wall / ours: {res['ratio simulate_fmu wall / ours']:.3f} "
          f"(goal >= 1: {'met' if res['goal_met'] else 'NOT met'}); load average "
          f"{res['load_average_start']} -> {res['load_average_end']}")
    if a.json:
        a.json.write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
