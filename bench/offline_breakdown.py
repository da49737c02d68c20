"""Where the offline closed loop spends its time: microseconds per 1 ms step, per part.

    python -m bench.offline_breakdown [--steps 20000]

Parts, each timed alone in this process (best of 3 blocks): fmpy's FMU2Slave set/doStep/get
with no logger (what ``simulate_fmu`` pays per step, roughly); the same through hil's
``FmuPlant`` adapter (which instantiates with ``loggingOn`` and a Python logger callback);
the ECU core (complementary estimation + mixed law + inverse MR model) alone, in Python and
compiled (``ecu.compiled``, called one step at a time through ctypes); the whole
``PlantLoop.tick`` with the in-process ECU (``hil-run --offline --offline-loop python``); and
the same ticks compiled (``hil.loop.compiled``, hil-run's default where it applies: the road's
heights at the tick starts included).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.peer_workers import DAMPER_MR, OUTPUTS, _fmpy_slave, _fmu, _road
from ecu.compiled import CompiledCore
from hil.cli import build_parser
from hil.cli.run import config_from_args
from hil.ecu_link.offline_ecu import build_offline_core as build_core
from hil.ecu_link.offline_ecu import offline_link
from hil.loop.compiled import CompiledLoop
from hil.loop.tick import PlantLoop, channel_layout
from hil.plant.factory import plant_parameters
from hil.plant.fmu import FmuPlant
from hil.record.channels import ChannelRecorder

STEP_S = 1e-3  # communication step [s]
INPUTS = ("zr", "current", "c_cmd")  # FMU inputs written each step
CURRENT_A, C_CMD = 1.5, 2000.0  # fixed coil current [A] and damping demand [N s/m] written


def _best_us(fn, steps: int, blocks: int = 3) -> float:
    """Best of ``blocks`` calls ``fn(k0, steps)`` (k0 = block * steps), in us per step."""
    best = float("inf")
    for b in range(blocks):
        t = time.perf_counter()
        fn(b * steps, steps)
        best = min(best, time.perf_counter() - t)
    return round(best / steps * 1e6, 2)


def _time_fmpy_slave(path: Path, zr: np.ndarray, h: float, steps: int) -> float:
    """us per step of fmpy's FMU2Slave setReal/doStep/getReal, no logger (road zr [m],
    step h [s])."""
    fmu, vr = _fmpy_slave(path)
    ins, outs = [vr[i] for i in INPUTS], [vr[o] for o in OUTPUTS]

    def raw(k0: int, n: int) -> None:
        for k in range(k0, k0 + n):
            fmu.setReal(ins, [float(zr[k]), CURRENT_A, C_CMD])
            fmu.doStep(k * h, h)
            fmu.getReal(outs)

    us = _best_us(raw, steps)
    fmu.terminate()
    fmu.freeInstance()
    return us


def _time_fmu_plant(path: Path, zr: np.ndarray, h: float, steps: int) -> tuple[float, float]:
    """us per step of hil's FmuPlant write/do_step/read: FMU debug logging on, then off."""
    plant = FmuPlant(path)
    plant.initialize(0.0, {"damper_mode": DAMPER_MR})
    write = plant.real_writer(list(INPUTS))
    read = plant.real_reader(list(OUTPUTS))

    base = [0]  # the second measurement continues in time where the first ended

    def adapter(k0: int, n: int) -> None:
        for k in range(base[0] + k0, base[0] + k0 + n):
            write([float(zr[k]), CURRENT_A, C_CMD])
            plant.do_step(k * h, h)
            read()

    logging_on = _best_us(adapter, steps)
    plant._fmu.setDebugLogging(False, [])  # what the FMU's per-call log messages cost
    base[0] = 3 * steps
    logging_off = _best_us(adapter, steps)
    plant.close()
    return logging_on, logging_off


def _time_ecu_core(core, h: float, steps: int) -> float:
    """us per ECU core step on random accelerations [m/s2] and deflections [m], step h [s]."""
    rng = np.random.default_rng(0)
    meas = [{"body_acc": float(a), "wheel_acc": float(b), "susp_defl": float(c)}
            for a, b, c in rng.normal(0, [1.0, 20.0, 0.01], (steps, 3))]

    def ecu(k0: int, n: int) -> None:
        for k in range(n):
            core.step(meas[k], h)

    return _best_us(ecu, steps)


def _time_compiled_core(core, h: float, steps: int) -> float:
    """us per compiled ECU core step (ctypes call included), the same inputs as
    :func:`_time_ecu_core`."""
    rng = np.random.default_rng(0)
    meas = [tuple(float(x) for x in row) for row in rng.normal(0, [1.0, 20.0, 0.01], (steps, 3))]
    compiled = CompiledCore(core)

    def ecu(k0: int, n: int) -> None:
        for k in range(n):
            compiled.step(meas[k], h)

    return _best_us(ecu, steps)


def _closed_loop(path: Path, zr: np.ndarray, h: float, capacity: int, config, params,
                 tmp: Path) -> tuple[PlantLoop, FmuPlant, ChannelRecorder]:
    """A PlantLoop with the in-process ECU (DBC scaling on), its link started."""
    names, units = channel_layout()
    recorder = ChannelRecorder(tmp, names, units, capacity)
    plant = FmuPlant(path)
    plant.initialize(0.0, {"damper_mode": DAMPER_MR})
    link = offline_link(config, build_core(config, params), h)
    loop = PlantLoop(plant, lambda t: float(zr[int(round(t / h))]), link, recorder, h)
    link.start(loop.initial_outputs(), 0.0)
    return loop, plant, recorder


def _time_compiled_loop(path: Path, zr: np.ndarray, h: float, steps: int, config,
                        params) -> float:
    """us per step of the compiled ticks (best of 3 runs of ``steps`` from tick 0)."""
    best = float("inf")
    for _ in range(3):
        with tempfile.TemporaryDirectory() as tmp:
            loop, plant, recorder = _closed_loop(path, zr, h, steps, config, params, Path(tmp))
            compiled = CompiledLoop(loop, loop.link)
            t = time.perf_counter()
            compiled.run(steps)
            best = min(best, time.perf_counter() - t)
            recorder.flush()
            plant.close()
    return round(best / steps * 1e6, 2)


def _time_plant_loop(path: Path, zr: np.ndarray, h: float, steps: int, config,
                     params) -> tuple[float, float, float]:
    """us per step of PlantLoop.tick with the in-process ECU, of writing channels.mf4 at
    the end (the default) and of writing channels.csv (--csv), spread over the 3 * steps
    recorded steps."""
    with tempfile.TemporaryDirectory() as tmp:
        loop, plant, recorder = _closed_loop(path, zr, h, 3 * steps, config, params, Path(tmp))

        def whole(k0: int, n: int) -> None:
            for k in range(k0, k0 + n):
                loop.tick(k)

        tick_us = _best_us(whole, steps)
        t = time.perf_counter()
        recorder.close()
        mdf_us = round((time.perf_counter() - t) / (3 * steps) * 1e6, 2)
        t = time.perf_counter()
        recorder.write_csv(Path(tmp) / "channels.csv")
        csv_us = round((time.perf_counter() - t) / (3 * steps) * 1e6, 2)
        plant.close()
    return tick_us, mdf_us, csv_us


def measure(steps: int = 20_000) -> dict:
    """Microseconds per step of each part (``steps`` steps of STEP_S per timed block)."""
    h = STEP_S
    zr = _road(6 * steps * h + 1.0, h)
    path = _fmu()
    res: dict = {"steps": steps}
    res["fmpy FMU2Slave set/doStep/get, no logger"] = _time_fmpy_slave(path, zr, h, steps)
    logging_on, logging_off = _time_fmu_plant(path, zr, h, steps)
    res["hil FmuPlant write/do_step/read (logging on)"] = logging_on
    res["hil FmuPlant write/do_step/read, FMU logging off"] = logging_off

    config = config_from_args(build_parser().parse_args(["--offline"]))
    params = plant_parameters(path, {})
    res["ECU core step (estimation + mixed + inverse MR)"] = _time_ecu_core(
        build_core(config, params), h, steps)
    res["ECU core step compiled (ecu.compiled, one ctypes call a step)"] = _time_compiled_core(
        build_core(config, params), h, steps)
    tick_us, mdf_us, csv_us = _time_plant_loop(path, zr, h, steps, config, params)
    res["PlantLoop.tick with the in-process ECU (hil-run --offline --offline-loop python)"] = (
        tick_us)
    res["the same ticks compiled (hil-run --offline)"] = _time_compiled_loop(
        path, zr, h, 3 * steps, config, params)
    res["channels.mf4 written at the end, per step"] = mdf_us
    res["channels.csv written at the end (--csv), per step"] = csv_us
    return res


def main(argv: list[str] | None = None) -> int:
    """Print the per-part cost table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    res = measure(a.steps)
    for k, v in res.items():
        if k != "steps":
            print(f"{v:8.2f} us/step  {k}")
    if a.json:
        a.json.write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
