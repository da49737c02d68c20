"""``hil-run``: the command line over the bench's library (a thin layer, one module per
subcommand, the parser built from them the way cantools builds its own).

Without a subcommand ``hil-run`` runs the bench (:mod:`hil.cli.run`); the subcommands are
``check`` (validate a plant FMU and its mapping), ``vcan-setup`` (create vcan0, needs root),
``characterize`` (the MR damper rig and the inverse-model fit), ``experiment`` (reproduce
the paper), ``sweep`` (a grid of offline runs on Dask, :mod:`hil.cli.sweep`) and ``replay``
(feed a recorded run's sensor frames to an ECU and compare its commands). Errors end as one
line ``hil-run: error: ...`` with exit code 2; ``--debug`` shows the traceback.
"""

from __future__ import annotations

import argparse
import sys
from types import ModuleType

from can_protocol.errors import CanProtocolError
from ecu.errors import EcuError
from hil.cli import characterize, check, experiment, replay, run, sweep, vcan_setup
from hil.cli.common import OneLineErrorParser, debug_option, exit_process
from hil.errors import HilError

PROG = "hil-run"
#: The subcommands, each a module with ``NAME`` and ``add_subparser(subparsers)``.
SUBCOMMANDS: tuple[ModuleType, ...] = (check, vcan_setup, characterize, experiment, sweep,
                                       replay)


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``hil-run``: the run's options, and one subparser per subcommand."""
    parser = OneLineErrorParser(
        prog=PROG,
        description="Real-time HIL bench for a semi-active (MR) quarter-car suspension. "
                    "Without a subcommand it runs the bench; subcommands: "
                    + ", ".join(m.NAME for m in SUBCOMMANDS) + " (each with --help).")
    run.add_arguments(parser)
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    parent = debug_option()
    subparsers = parser.add_subparsers(dest="command", metavar="SUBCOMMAND",
                                       parser_class=OneLineErrorParser)
    for module in SUBCOMMANDS:
        module.add_subparser(subparsers, parent)
    parser.set_defaults(func=_run_or_check)
    return parser


def _run_or_check(args: argparse.Namespace) -> int:
    """The default command: the run, or with ``--check`` the check of its plant."""
    if args.check:
        if args.fmu is None:
            print(f"{PROG}: error: give the FMU to check (--fmu PATH)", file=sys.stderr)
            return 2
        return check.report(args.fmu, args.mapping, args.controller, args.sensors,
                            args.damper)
    return run.run(args)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``hil-run``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    args.argv = argv
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except (HilError, CanProtocolError, EcuError, OSError) as exc:
        if getattr(args, "debug", False):
            raise
        notes = "".join(f" ({note})" for note in getattr(exc, "__notes__", []))
        print(f"{PROG}: error: {exc}{notes}", file=sys.stderr)
        return 2


def console() -> None:
    """The ``hil-run`` console script: :func:`main`, its result the exit status
    (:func:`~hil.cli.common.exit_process`)."""
    exit_process(main())


if __name__ == "__main__":
    console()
