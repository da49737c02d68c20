"""The peers of ``hil-run``, each run in its own process by :mod:`bench.peers`.

    python -m bench.peer_workers KIND --rate 1000 --duration 10 --json OUT [--rt-setup]

KIND is one of:

- ``fmpy-rt``: the floor anyone would write: FMU2Slave instantiated once, then per tick
  setReal / doStep / getReal, sleeping to an absolute deadline (``time.sleep``, no spin).
  ``--rt-setup`` adds hil's process setup (SCHED_FIFO, mlockall, pinning, GC off).
- ``fmpy-loop``: the same loop without pacing (steps/s).
- ``simulate-fmu``: ``fmpy.simulate_fmu`` open loop, output interval = the step (steps/s).
- ``libcosim-rt``: libcosim (``libcosimpy``) with its real-time pacing on; lateness from the
  timestamps libcosim logs for every ``fmi2DoStep`` call (trace level, 1 us resolution),
  against deadlines placed so that the earliest step is on time (libcosim's own reference
  time is not visible from outside).
- ``libcosim``: libcosim stepping the FMU open loop as fast as it can (steps/s).

Offline figures time the whole call, FMU loading and initialisation included, as
``hil-run --offline`` reports its own (which also includes writing channels.csv).

All use the quarter-car FMU (FMI 2.0 CS) with the MR damper (``damper_mode`` = 2).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import re
import sys
import time
from pathlib import Path

import fmpy
import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import plant_fmu  # noqa: E402
from hil.loop.scheduler import percentiles_us  # noqa: E402
from hil.road import make_road  # noqa: E402
from rt_process import prepare_realtime, release_realtime  # noqa: E402

OUTPUTS = ("body_acc", "wheel_acc", "susp_defl", "body_vel", "wheel_vel", "defl_vel",
           "tire_load", "damper_force", "body_pos", "wheel_pos")
DAMPER_MR = 2


def _fmu() -> Path:
    """The quarter-car FMU (FMI 2.0 co-simulation) with the MR damper."""
    return plant_fmu.fmu_path("quarter_car", 2)


def _road(duration: float, h: float) -> np.ndarray:
    """ISO 8608 road heights [m] at 10 m/s, sampled every h [s] for duration [s]."""
    road = make_road("iso8608", speed=10.0, duration=duration, seed=0)
    return np.asarray(road.height(np.arange(int(round(duration / h))) * h), float)


def timing_stats(lateness_ns: np.ndarray, exec_ns: np.ndarray | None, period_ns: int) -> dict:
    """Lateness (and execution time) percentiles [us] and overruns (lateness >= period)."""
    n = int(lateness_ns.size)
    over = int(np.count_nonzero(lateness_ns >= period_ns))
    out = {"ticks": n, "overruns": over,
           "overruns_per_10k": round(1e4 * over / n, 3) if n else None,
           "lateness_us": percentiles_us(lateness_ns)}
    if exec_ns is not None:
        out["exec_us"] = percentiles_us(exec_ns)
    return out


def _fmpy_slave(path: Path):
    """An initialised FMU2Slave in MR damper mode, and its value references by name."""
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="peer")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.setInteger([vr["damper_mode"]], [DAMPER_MR])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu, vr


def fmpy_loop(rate: float, duration: float, paced: bool = True, rt_setup: bool = False) -> dict:
    """The plain fmpy loop; timing per tick when ``paced``, else steps/s."""
    h = 1.0 / rate
    zr = _road(duration, h)
    n = zr.size
    fmu, vr = _fmpy_slave(_fmu())
    ins = [vr["zr"], vr["current"], vr["c_cmd"]]
    outs = [vr[o] for o in OUTPUTS]
    notes: list[str] = []
    if rt_setup:
        cpus = sorted(os.sched_getaffinity(0))
        notes = prepare_realtime(cpus[-1] if len(cpus) > 1 else None)
    period = round(1e9 / rate)
    late = np.zeros(n, np.int64)
    exe = np.zeros(n, np.int64)
    clock = time.perf_counter_ns
    t_wall = time.perf_counter()
    t0 = clock() + 2_000_000
    for k in range(n):
        if paced:
            remaining = t0 + k * period - clock()
            if remaining > 0:
                time.sleep(remaining * 1e-9)
        start = clock()
        fmu.setReal(ins, [float(zr[k]), 1.5, 2000.0])
        fmu.doStep(k * h, h)
        fmu.getReal(outs)
        end = clock()
        late[k] = start - (t0 + k * period)
        exe[k] = end - start
    wall = time.perf_counter() - t_wall
    if rt_setup:
        release_realtime()
    fmu.terminate()
    fmu.freeInstance()
    if not paced:
        return {"steps": n, "wall_s": round(wall, 4), "steps_per_s": round(n / wall, 1),
                "exec_us": timing_stats(exe, None, period)["lateness_us"]}
    out = timing_stats(late, exe, period)
    out["setup"] = notes
    return out


def simulate_fmu(rate: float, duration: float) -> dict:
    """fmpy.simulate_fmu open loop (default inputs), communication step 1/rate [s]."""
    path = _fmu()
    h = 1.0 / rate
    n = int(round(duration / h))
    t = time.perf_counter()
    res = fmpy.simulate_fmu(path, stop_time=n * h, output_interval=h,
                            start_values={"damper_mode": DAMPER_MR}, output=list(OUTPUTS))
    wall = time.perf_counter() - t
    return {"steps": n, "rows": int(res.size), "wall_s": round(wall, 4),
            "steps_per_s": round(n / wall, 1)}


_LOG_TIME = re.compile(rb"^\[(\d{4}-\d\d-\d\d \d\d:\d\d:\d\d\.\d{6})\].*fmi2DoStep\s*$")


def _libcosim_execution(path: Path, h: float):
    """A libcosim execution of the FMU at step h [s], in MR damper mode."""
    # libcosimpy is optional (the bench extra) and heavy: imported only for the libcosim peers
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimSlave import CosimLocalSlave

    ex = CosimExecution.from_step_size(int(round(h * 1e9)))
    idx = ex.add_local_slave(CosimLocalSlave(fmu_path=str(path), instance_name="qc"))
    ref = {v.name.decode(): v.reference for v in ex.slave_variables(idx)}
    ex.integer_initial_value(idx, ref["damper_mode"], DAMPER_MR)
    return ex


def _stdout_to_file(path: Path) -> int:
    """Point file descriptor 1 at ``path`` (truncated); returns a copy of the old stdout fd."""
    sys.stdout.flush()
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    saved = os.dup(1)
    os.dup2(fd, 1)
    os.close(fd)
    return saved


def _restore_stdout(saved: int) -> None:
    """Undo :func:`_stdout_to_file` with the fd it returned."""
    sys.stdout.flush()
    os.dup2(saved, 1)
    os.close(saved)


def _logged_step_times(log_path: Path) -> np.ndarray:
    """Start times [s, Unix epoch] of the fmi2DoStep calls in libcosim's trace log, without
    the first (the uncounted warm-up step)."""
    stamps = []
    with open(log_path, "rb") as f:
        for line in f:
            m = _LOG_TIME.match(line)
            if m:
                stamps.append(_dt.datetime.strptime(m.group(1).decode(),
                                                    "%Y-%m-%d %H:%M:%S.%f").timestamp())
    return np.asarray(stamps[1:])


def _logged_lateness(log_path: Path, t_call: float, rate: float) -> dict:
    """Timing figures from libcosim's doStep log stamps; t_call [s, Unix epoch] is when the
    paced simulate call started, rate [Hz] the step rate."""
    ts = _logged_step_times(log_path)
    if ts.size < 2:
        return {"error": "no fmi2DoStep lines in libcosim's trace log"}
    period = round(1e9 / rate)
    k = np.arange(ts.size)
    # libcosim's pacing reference is not visible from outside (its timer restarts when
    # real time is enabled): take the earliest step, relative to its slot, as on time.
    rel_ns = np.round((ts - t_call) * 1e9).astype(np.int64) - k * period
    late_ns = rel_ns - rel_ns.min()
    out = timing_stats(late_ns, None, period)
    out["logged_steps"] = int(ts.size)
    out["how"] = ("doStep start times from libcosim's trace log (1 us resolution), "
                  "against deadlines t_ref + k h, t_ref set so that the earliest step "
                  "is on time (optimistic by that step's own lateness)")
    return out


def libcosim_run(rate: float, duration: float, realtime: bool, log_path: Path | None) -> dict:
    """libcosim stepping the FMU at rate [Hz] for duration [s]; in real time, lateness from
    its doStep log timestamps (the log goes to ``log_path``)."""
    # libcosimpy is optional (the bench extra) and heavy: imported only for the libcosim peers
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    h = 1.0 / rate
    n = int(round(duration / h))
    path = _fmu()
    saved_stdout = None
    if realtime:
        if log_path is None:
            raise ValueError("libcosim-rt needs --log")
        saved_stdout = _stdout_to_file(log_path)  # libcosim's log goes to stdout
        log_output_level(CosimLogLevel.TRACE)
    else:
        log_output_level(CosimLogLevel.ERROR)
    step_ns = int(round(h * 1e9))
    t = time.perf_counter()
    ex = _libcosim_execution(path, h)
    if realtime:  # initialisation and one step first, not counted
        ex.simulate_until(step_ns)
        ex.real_time_simulation_enabled(True)
        t = time.perf_counter()
    t_call = time.time()  # the clock of libcosim's log stamps; its timer starts in the call
    ok = ex.simulate_until(step_ns * (n + 1 if realtime else n))
    wall = time.perf_counter() - t
    status = ex.status()
    out = {"steps": n, "ok": bool(ok), "wall_s": round(wall, 4),
           "steps_per_s": round(n / wall, 1),
           "real_time_factor": round(float(status.real_time_factor), 4)}
    if saved_stdout is not None:
        _restore_stdout(saved_stdout)
        out.update(_logged_lateness(log_path, t_call, rate))
    return out


def main(argv: list[str] | None = None) -> int:
    """Run one peer and write its figures as JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("kind", choices=("fmpy-rt", "fmpy-loop", "simulate-fmu", "libcosim-rt",
                                     "libcosim"))
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--rt-setup", action="store_true")
    ap.add_argument("--log", type=Path, help="libcosim-rt: where libcosim's log goes")
    ap.add_argument("--json", type=Path, required=True)
    a = ap.parse_args(argv)
    if a.kind == "fmpy-rt":
        res = fmpy_loop(a.rate, a.duration, True, a.rt_setup)
    elif a.kind == "fmpy-loop":
        res = fmpy_loop(a.rate, a.duration, False)
    elif a.kind == "simulate-fmu":
        res = simulate_fmu(a.rate, a.duration)
    else:
        res = libcosim_run(a.rate, a.duration, a.kind == "libcosim-rt", a.log)
    a.json.write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
