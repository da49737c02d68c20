"""FMU cost per 1 ms step and damper mode, as figures (wraps :mod:`bench.fmu_step_cost`).

    python -m bench.fmu_cost [--steps 20000] [--fmpy-steps 5000]

C: CPU time of ``fmi2DoStep`` in a compiled harness (best of 9 blocks), with and without
setting the 3 inputs and getting the 10 outputs; fmpy: wall time through ``FMU2Slave``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from bench import fmu_step_cost

GOAL_C_US = 2.0


def measure(steps: int = 20_000, fmpy_steps: int = 5_000) -> dict:
    """Microseconds per 1 ms step, per damper mode."""
    c = fmu_step_cost.c_cost(steps)
    py = fmu_step_cost.fmpy_cost(fmpy_steps)
    modes = {}
    for m, name in enumerate(fmu_step_cost.MODES):
        modes[name] = {"c_cpu_us": c[(m, 0)][0], "c_wall_us": c[(m, 0)][1],
                       "c_io_cpu_us": c[(m, 1)][0], "fmpy_us": round(py[(m, 0)], 3),
                       "fmpy_io_us": round(py[(m, 1)], 3)}
    return {"modes": modes, "goal_c_us": GOAL_C_US,
            "goal_met": modes["mr"]["c_cpu_us"] <= GOAL_C_US}


def main(argv: list[str] | None = None) -> int:
    """Print the per-mode cost table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--fmpy-steps", type=int, default=5_000)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args(argv)
    res = measure(a.steps, a.fmpy_steps)
    for name, m in res["modes"].items():
        print(f"{name:8s} C {m['c_cpu_us']:.3f} us (+io {m['c_io_cpu_us']:.3f}), fmpy "
              f"{m['fmpy_us']:.2f} us (+io {m['fmpy_io_us']:.2f})")
    print(f"goal <= {GOAL_C_US} us per step in C (mr): {'met' if res['goal_met'] else 'NOT met'}")
    if a.json:
        a.json.write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
