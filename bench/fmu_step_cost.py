"""Cost of one 1 ms doStep of the quarter-car plant, per damper mode, in C and via fmpy.

    python bench/fmu_step_cost.py [--steps N]

C: a small harness is compiled on the fly against the FMU's own sources (FMI 2.0 front
end, linked statically) and calls fmi2DoStep in a loop, with and without setting the
inputs / reading all outputs every step. fmpy: the built FMU through FMU2Slave.
The goal is <= 2 us per 1 ms step in C (10 RK4 steps of h_int = 0.1 ms).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402

from plant_fmu import build, codegen, fmu_path  # noqa: E402
from plant_fmu.variables import QUARTER_CAR  # noqa: E402

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "fmi2Functions.h"
#include "model_vars.h"

static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c,
                   fmi2String m, ...) { (void)e; (void)n; (void)s; (void)c; puts(m); }

static double now(clockid_t id) {
    struct timespec ts; clock_gettime(id, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

int main(int argc, char **argv) {
    long n = argc > 1 ? atol(argv[1]) : 20000, k;
    int mode;
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2ValueReference in[3] = {VR_zr, VR_current, VR_c_cmd};
    fmi2ValueReference out[10] = {VR_body_acc, VR_wheel_acc, VR_susp_defl, VR_body_vel,
        VR_wheel_vel, VR_defl_vel, VR_tire_load, VR_damper_force, VR_body_pos, VR_wheel_pos};
    double y[10], sink = 0.0;
    for (mode = 0; mode < 3; mode++) {
        int io;
        for (io = 0; io < 2; io++) {
            fmi2ValueReference vr_mode = VR_damper_mode;
            fmi2Component c = fmi2Instantiate("bench", fmi2CoSimulation, MODEL_GUID, "", &cb,
                                              fmi2False, fmi2False);
            double t0, t1, w0, w1, best, best_wall;
            int r;
            fmi2SetupExperiment(c, fmi2False, 0, 0, fmi2False, 0);
            fmi2SetInteger(c, &vr_mode, 1, &mode);
            fmi2EnterInitializationMode(c);
            fmi2ExitInitializationMode(c);
            best = best_wall = 1e30;
            for (r = 0; r < 9; r++) {  /* best of 9 blocks: robust to a loaded machine */
                long k0 = r * n;
                t0 = now(CLOCK_THREAD_CPUTIME_ID);
                w0 = now(CLOCK_MONOTONIC);
                for (k = k0; k < k0 + n; k++) {
                    if (io) {
                        double u[3];
                        u[0] = 0.02 * ((k / 100) % 2);   /* 5 Hz square road */
                        u[1] = 1.0 + (k % 700) * 0.002;  /* current ramps within [1, 2.4] A */
                        u[2] = 1200.0 + (k % 500) * 4.0;
                        fmi2SetReal(c, in, 3, u);
                    }
                    if (fmi2DoStep(c, k * 1e-3, 1e-3, fmi2True) != fmi2OK) return 1;
                    if (io) { fmi2GetReal(c, out, 10, y); sink += y[0]; }
                }
                t1 = now(CLOCK_THREAD_CPUTIME_ID);
                w1 = now(CLOCK_MONOTONIC);
                if (t1 - t0 < best) best = t1 - t0;
                if (w1 - w0 < best_wall) best_wall = w1 - w0;
            }
            printf("%d %d %.4f %.4f\n", mode, io, best / n * 1e6, best_wall / n * 1e6);
            fmi2FreeInstance(c);
        }
    }
    fprintf(stderr, "%g\n", sink);
    return 0;
}
"""

MODES = ("passive", "ideal", "mr")
EXTRA = os.environ.get("BENCH_CFLAGS", "").split()  # e.g. "-march=native"


def c_cost(steps: int) -> dict[tuple[int, int], tuple[float, float]]:
    """(CPU, wall) us per doStep in C, best of 9 blocks, keyed by (damper_mode, with_io)."""
    with tempfile.TemporaryDirectory() as t:
        tmp = Path(t)
        guid = build.guid(QUARTER_CAR, 2)
        (tmp / "model_vars.h").write_text(codegen.c_header(QUARTER_CAR, guid))
        (tmp / "model_vars.c").write_text(codegen.c_table(QUARTER_CAR))
        (tmp / "harness.c").write_text(HARNESS)
        srcs = [build.C_DIR / s for s in (*build.GLUE_SOURCES, "glue/fmi2_api.c",
                                           *QUARTER_CAR.c_sources)]
        exe = tmp / "harness"
        cmd = [*build.find_compiler().split(), *EXTRA, "-std=c99", "-O2",
               f"-I{build.fmi_header_dir()}", f"-I{tmp}",
               *[f"-I{build.C_DIR / d}" for d in build.INCLUDE_DIRS], "-o",
               str(exe), str(tmp / "harness.c"), str(tmp / "model_vars.c"), *map(str, srcs),
               "-lm"]
        subprocess.run(cmd, check=True)
        out = subprocess.run([str(exe), str(steps)], check=True, capture_output=True,
                             text=True).stdout
    res = {}
    for row in out.strip().splitlines():
        mode, io, cpu, wall = row.split()
        res[(int(mode), int(io))] = (float(cpu), float(wall))
    return res


def fmpy_cost(steps: int) -> dict[tuple[int, int], float]:
    """us per doStep through fmpy's FMU2Slave, keyed by (damper_mode, with_io)."""
    path = fmu_path("quarter_car", 2)
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipdir = extract(path)
    ins = [vr["zr"], vr["current"], vr["c_cmd"]]
    outs = [vr[n] for n in ("body_acc", "wheel_acc", "susp_defl", "body_vel", "wheel_vel",
                            "defl_vel", "tire_load", "damper_force", "body_pos", "wheel_pos")]
    res = {}
    for mode in range(3):
        for io in (0, 1):
            fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                            modelIdentifier="quarter_car", instanceName="bench")
            fmu.instantiate()
            fmu.setupExperiment(startTime=0.0)
            fmu.setInteger([vr["damper_mode"]], [mode])
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            best = float("inf")
            for block in range(5):  # best of 5 blocks
                t0 = time.perf_counter()
                for k in range(block * steps, (block + 1) * steps):
                    if io:
                        fmu.setReal(ins, [0.02 * ((k // 100) % 2), 1.5, 2000.0])
                    fmu.doStep(k * 1e-3, 1e-3)
                    if io:
                        fmu.getReal(outs)
                best = min(best, time.perf_counter() - t0)
            res[(mode, io)] = best / steps * 1e6
            fmu.terminate()
            fmu.freeInstance()
    return res


def main(argv: list[str] | None = None) -> int:
    """Print the cost table (microseconds per 1 ms communication step)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20_000,
                    help="steps per C block (best of 9 blocks)")
    ap.add_argument("--fmpy-steps", type=int, default=5_000, help="steps per fmpy block")
    args = ap.parse_args(argv)
    c = c_cost(args.steps)
    py = fmpy_cost(args.fmpy_steps)
    print("us per 1 ms doStep (h_int = 0.1 ms: 10 RK4 steps); C: thread CPU time and wall")
    print("time, best of 9 blocks; fmpy: wall time, best of 5 blocks; +io: set the 3 inputs")
    print("and get the 10 outputs every step")
    print(f"{'mode':8s} {'C cpu':>7s} {'C wall':>7s} {'C+io cpu':>9s} {'fmpy':>7s} "
          f"{'fmpy+io':>8s}")
    for m, name in enumerate(MODES):
        print(f"{name:8s} {c[(m, 0)][0]:7.3f} {c[(m, 0)][1]:7.3f} {c[(m, 1)][0]:9.3f} "
              f"{py[(m, 0)]:7.2f} {py[(m, 1)]:8.2f}")
    ok = c[(2, 0)][0] <= 2.0
    print(f"goal <= 2 us per step in C (mr mode, CPU time): {'met' if ok else 'NOT met'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
