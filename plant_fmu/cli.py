"""``plant-fmu``: build the plant FMUs and tell where they are.

    plant-fmu build                          rebuild every FMU, print the paths
    plant-fmu path [--model M] [--fmi 2|3]   path of one FMU (built if missing)
"""

from __future__ import annotations

import argparse
import sys

from .build import FMI_VERSIONS, build_all, ensure_fmu
from .errors import PlantFmuError
from .variables import MODELS


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="plant-fmu", description="Build the plant FMUs.")
    sub = p.add_subparsers(dest="command", required=True)
    sub.add_parser("build", help="rebuild every FMU and print the paths")
    path = sub.add_parser("path", help="print the path of one FMU (built if missing)")
    path.add_argument("--model", choices=sorted(MODELS), default="quarter_car")
    path.add_argument("--fmi", type=int, choices=FMI_VERSIONS, default=2)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``plant-fmu`` console script; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        if args.command == "build":
            for path in build_all():
                print(path)
        else:
            print(ensure_fmu(args.model, args.fmi))
    except PlantFmuError as e:
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        print(f"plant-fmu: error: {first}", file=sys.stderr)
        if len(str(e).splitlines()) > 1:
            print("\n".join(str(e).splitlines()[1:]), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
