"""``hil-run check FMU``: will this plant FMU (or system file) and its mapping run on the bench?
Answered without running; exit code 1 when an error is found, else 0."""

from __future__ import annotations

import argparse
from pathlib import Path

from hil.check import check_fmu
from hil.config import RunConfig
from hil.kinds import CHOICES
from hil.plant.roles import DAMPER_INPUT

NAME = "check"


def add_subparser(subparsers: argparse._SubParsersAction,
                  parent: argparse.ArgumentParser) -> None:
    """Register ``check`` and its options."""
    p = subparsers.add_parser(NAME, parents=[parent],
                              description=__doc__.split("\n")[0])
    p.add_argument("fmu", type=Path, help="the .fmu file or a system .toml file")
    p.add_argument("--map", dest="mapping", type=Path, help="mapping file (TOML)")
    d = RunConfig()
    p.add_argument("--controller", default=d.controller,
                   help=f"check the roles this controller needs (default {d.controller}, as "
                        "a run)")
    p.add_argument("--sensors", default=d.sensors, choices=CHOICES.sensor_modes,
                   help=f"what the ECU sees (default {d.sensors}, as a run)")
    p.add_argument("--damper", default=d.damper, choices=tuple(DAMPER_INPUT),
                   help=f"check its input role (default {d.damper}, as a run; a plant with "
                        "its own damper runs with passive)")
    p.add_argument("--quiet", "-q", action="store_true", help="print only the problems")
    p.set_defaults(func=run)


def report(fmu: Path, mapping: Path | None, controller: str | None, sensors: str,
           damper: str | None, quiet: bool = False, debug: bool = False) -> int:
    """Print the listing and the problems of ``fmu``; 1 when there is an error, else 0.
    With ``debug`` the first error made of an exception is raised (its traceback shown)."""
    listing: list[str] = []
    problems = check_fmu(fmu, mapping, controller, sensors, damper, listing)
    causes = [p.cause for p in problems if p.cause is not None]
    if debug and causes:
        raise causes[0]
    if not quiet:
        for line in listing:
            print(line)
    for prob in problems:
        print(prob)
    errors = sum(p.severity == "error" for p in problems)
    warnings = len(problems) - errors
    print(f"{fmu}: {errors} error(s), {warnings} warning(s)"
          + ("" if errors else "; the bench can run it"))
    return 1 if errors else 0


def run(args: argparse.Namespace) -> int:
    """``hil-run check`` with parsed options."""
    return report(args.fmu, args.mapping, args.controller, args.sensors, args.damper,
                  args.quiet, args.debug)
