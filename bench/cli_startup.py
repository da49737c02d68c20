"""Start-up of ``hil-run --help`` against python-can's own ``python -m can.logger --help``.

    python -m bench.cli_startup [--repeats 9] [--json FILE]

Both processes pay the same ``import can`` (with asammdf and pandas behind it, about 0.6 s of
their start-up); what ``hil-run`` adds is its own parser. The subcommands are loaded only when
they run (:data:`hil.cli.SUBCOMMANDS`), so ``--help`` should cost about what python-can's
does: the goal of issue 28 is a ratio of at most 1.2.

The two commands alternate, ``--repeats`` times each after one untimed run of each (which
compiles the bytecode into a temporary ``PYTHONPYCACHEPREFIX``, as an installed package has
it); printed are the median and all wall times of each, the ratio of the medians and the load
averages before and after. The console script ``hil-run`` beside this Python is timed when it
is there (an installed tree), else ``python -m hil.cli``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
from pathlib import Path

from bench.common import load_average
from bench.offline_process import bytecode_env, time_process

#: The goal: hil-run --help within this factor of python -m can.logger --help.
GOAL_RATIO = 1.2
TIMEOUT_S = 60.0


def hil_help_command() -> list[str]:
    """``hil-run --help``: the console script beside this Python, else ``-m hil.cli``."""
    script = Path(sys.executable).with_name("hil-run")
    return [str(script), "--help"] if script.exists() else [sys.executable, "-m", "hil.cli",
                                                            "--help"]


def can_logger_help_command() -> list[str]:
    """python-can's ``python -m can.logger --help``."""
    return [sys.executable, "-m", "can.logger", "--help"]


def measure(repeats: int = 9) -> dict:
    """Wall times [s] of both commands, alternating, ``repeats`` each; medians and ratio."""
    commands = {"hil-run --help": hil_help_command(),
                "python -m can.logger --help": can_logger_help_command()}
    walls: dict[str, list[float]] = {name: [] for name in commands}
    res: dict = {"repeats": repeats, "load_average_start": [round(v, 2)
                                                            for v in load_average()]}
    with tempfile.TemporaryDirectory(prefix="bench-cli-") as tmp:
        env = bytecode_env(Path(tmp) / "pycache")
        for cmd in commands.values():
            time_process(cmd, TIMEOUT_S, env)  # untimed: compiles the bytecode
        for _ in range(max(1, repeats)):
            for name, cmd in commands.items():
                walls[name].append(round(time_process(cmd, TIMEOUT_S, env), 4))
    for name, values in walls.items():
        res[name] = {"command": commands[name], "median_s": round(statistics.median(values), 4),
                     "all_s": values}
    ours, theirs = (res[name]["median_s"] for name in commands)
    res["ratio"] = round(ours / theirs, 3)
    res["goal_ratio"] = GOAL_RATIO
    res["goal_met"] = res["ratio"] <= GOAL_RATIO
    res["load_average_end"] = [round(v, 2) for v in load_average()]
    return res


def main(argv: list[str] | None = None) -> int:
    """Print both medians, the ratio against the goal and the load averages."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=9, help="processes of each (median kept)")
    ap.add_argument("--json", type=Path, help="also write the results here")
    a = ap.parse_args(argv)
    res = measure(a.repeats)
    for name in ("hil-run --help", "python -m can.logger --help"):
        r = res[name]
        print(f"{r['median_s']:7.3f} s median  {name}  (all {r['all_s']})")
    print(f"ratio {res['ratio']:.3f} (goal <= {GOAL_RATIO}: "
          f"{'met' if res['goal_met'] else 'NOT met'}); load average "
          f"{res['load_average_start']} -> {res['load_average_end']}")
    if a.json:
        a.json.write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
