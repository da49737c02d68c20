"""The main run of ``hil-run`` (no subcommand) at work: the run the options
(:mod:`hil.cli.run`) describe and its printed report, or with ``--check`` the check of its
plant. Loaded by ``hil-run`` only when a run starts (:data:`hil.cli.MAIN_RUN`), so that
``hil-run --help`` does not load the bench."""

from __future__ import annotations

import argparse
import sys

from hil.cli import check
from hil.cli.run import config_from_args, print_report
from hil.record.verdict import Verdict
from hil.run import execute


def main(args: argparse.Namespace) -> int:
    """The run, or with ``--check`` the check of its plant; the exit code."""
    if args.check:
        if args.fmu is None:
            print("hil-run: error: give the FMU to check (--fmu PATH)", file=sys.stderr)
            return 2
        return check.report(args.fmu, args.mapping, args.controller, args.sensors,
                            args.damper)
    return run(args)


def run(args: argparse.Namespace) -> int:
    """Run the bench as the options say; the exit code of its verdict."""
    summary = execute(config_from_args(args))
    print_report(summary)
    return Verdict(**summary["verdict"]).exit_code(args.accept_degraded)
