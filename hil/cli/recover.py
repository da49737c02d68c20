"""``hil-run recover RUN``: close the folder of a run whose process was killed (SIGKILL, a
crash, the machine losing power), so that every tool reads it: ``channels.mf4`` from the
rows it had written, the summary ``stopped`` with the reason ``killed``, the phase and the
span covered. A run still going is left alone. Exit code 0 when the folder is closed (now
or before), 1 when its run is still going, 2 on an error."""

from __future__ import annotations

import argparse
from pathlib import Path

from hil.cli.starting import PROG
from hil.record.recovery import RunStillRunning, recover
from hil.record.summary import read_summary

NAME = "recover"


def add_subparser(subparsers: argparse._SubParsersAction,
                  parent: argparse.ArgumentParser) -> None:
    """Register ``recover`` and its options."""
    p = subparsers.add_parser(NAME, parents=[parent],
                              help="close the folder of a run that was killed",
                              description=__doc__.split("\n\n")[0].split(": ", 1)[1])
    p.add_argument("run_folder", type=Path, help="the run's folder (its summary.json says "
                                                  "running)")
    p.add_argument("--force", action="store_true",
                   help="recover a run started on another host (whose process this machine "
                        "cannot see) once you know it has ended")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """``hil-run recover`` with parsed options."""
    status = read_summary(args.run_folder)["status"]
    if status != "running":
        print(f"{PROG} {NAME}: {args.run_folder}: nothing to recover, the run is already "
              f"{status}")
        return 0
    try:
        recover(args.run_folder, force=args.force)
    except RunStillRunning as exc:
        print(f"{PROG} {NAME}: {exc}")
        return 1
    return 0
