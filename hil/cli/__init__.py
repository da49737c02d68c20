"""``hil-run``: the command line over the bench's library (a thin layer, one module per
subcommand, each loaded only when it runs, the way cantools loads its subparsers).

Without a subcommand ``hil-run`` runs the bench (options :mod:`hil.cli.run`, the run itself
:mod:`hil.cli.bench`); the subcommands are ``check`` (validate a plant FMU and its mapping),
``vcan-setup`` (create vcan0, needs root), ``characterize`` (the MR damper rig and the
inverse-model fit), ``experiment`` (reproduce the paper), ``sweep`` (a grid of offline runs on
Dask, :mod:`hil.cli.sweep`), ``replay`` (feed a recorded run's sensor frames to an ECU and
compare its commands) and ``recover`` (close the folder of a run that was killed). Errors end
as one line ``hil-run: error: ...`` with exit code 2; ``--debug`` shows the traceback. Ctrl-C
or SIGTERM at any moment ends it with one line and exit 130 (:mod:`hil.cli.starting` while it
loads).

The commands are a registry (:data:`SUBCOMMANDS`, :data:`MAIN_RUN`): each names its module,
which :func:`importlib.import_module` loads only when that command runs. ``hil-run --help``
lists the subcommands from the table alone, without their libraries (dask, the paper, the
rig), and a run loads none of the subcommands. This is the project's one lazy import of its
own modules (``tests/layout`` reads the table as imports of this module).
"""

from __future__ import annotations

from hil.cli import starting  # first: a Ctrl-C while the rest loads ends in one line

# isort: split

import argparse
import importlib
import sys
from dataclasses import dataclass
from types import ModuleType

from can_protocol.errors import CanProtocolError
from ecu.errors import EcuError
from hil.cli import run
from hil.cli.common import OneLineErrorParser, debug_option, exit_process
from hil.cli.starting import PROG
from hil.errors import HilError
from hil.loop.interrupts import raise_on_sigterm, stop_words
from hil.record.verdict import EXIT_USER_STOP


@dataclass(frozen=True)
class Command:
    """A command of ``hil-run``: its name, the module that does it (imported by name only
    when it runs) and its line in ``hil-run --help``."""

    name: str
    module: str
    help: str

    def load(self) -> ModuleType:
        """The command's module, imported now (once per process)."""
        return importlib.import_module(self.module)


#: The subcommands; each module has ``NAME`` and ``add_subparser(subparsers, parent)``.
SUBCOMMANDS: tuple[Command, ...] = (
    Command("check", "hil.cli.check", "validate a plant FMU and its mapping without running"),
    Command("vcan-setup", "hil.cli.vcan_setup", "create a virtual CAN interface (root)"),
    Command("characterize", "hil.cli.characterize",
            "MR damper rig characterization and inverse-model fit"),
    Command("experiment", "hil.cli.experiment", "reproduce the paper's tables and figures"),
    Command("sweep", "hil.cli.sweep",
            "run a grid of offline runs on Dask (this machine or a cluster) into one table"),
    Command("replay", "hil.cli.replay", "replay a recorded run's sensor frames to an ECU"),
    Command("recover", "hil.cli.recover", "close the folder of a run that was killed"),
)
#: The main run (no subcommand): its options are :mod:`hil.cli.run`'s, its work this module's
#: ``main(args)``.
MAIN_RUN = Command("", "hil.cli.bench", "run the bench")


def _parser(chosen: str | None) -> argparse.ArgumentParser:
    """The parser of ``hil-run`` with the ``chosen`` subcommand's own parser loaded and the
    others as names and help lines only (they take any arguments)."""
    parser = OneLineErrorParser(
        prog=PROG,
        description="Real-time HIL bench for a semi-active (MR) quarter-car suspension. "
                    "Without a subcommand it runs the bench; subcommands: "
                    + ", ".join(c.name for c in SUBCOMMANDS) + " (each with --help).")
    run.add_arguments(parser)
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    parent = debug_option()
    subparsers = parser.add_subparsers(dest="command", metavar="SUBCOMMAND",
                                       parser_class=OneLineErrorParser)
    for command in SUBCOMMANDS:
        if command.name == chosen:
            command.load().add_subparser(subparsers, parent)
        else:
            subparsers.add_parser(command.name, help=command.help, add_help=False)
    parser.set_defaults(func=_main_run)
    return parser


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser of ``hil-run`` for ``argv``: the run's options, and the parser of the
    subcommand ``argv`` names (found by a first parse that loads none of them)."""
    chosen, _rest = _parser(None).parse_known_args(argv or [])
    return _parser(chosen.command)


def _main_run(args: argparse.Namespace) -> int:
    """The default command: the run, or with ``--check`` the check of its plant."""
    return MAIN_RUN.load().main(args)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``hil-run``. Ctrl-C or SIGTERM at any moment ends it with one line
    and exit 130 (a run folder made by then holds the verdict, ``stopped``)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    args = None
    try:
        args = build_parser(argv).parse_args(argv)
        args.argv = argv
        if args.func is _main_run:
            MAIN_RUN.load()
        starting.loaded()  # the command's modules are in: a Ctrl-C from now is its own
        return args.func(args)
    except KeyboardInterrupt as exc:
        notes = "; ".join(getattr(exc, "__notes__", []))
        print(f"{PROG}: interrupted ({stop_words(exc)})" + (f": {notes}" if notes else ""),
              file=sys.stderr)
        return EXIT_USER_STOP
    except (HilError, CanProtocolError, EcuError, OSError) as exc:
        if getattr(args, "debug", False):
            raise
        notes = "".join(f" ({note})" for note in getattr(exc, "__notes__", []))
        print(f"{PROG}: error: {exc}{notes}", file=sys.stderr)
        return 2


def console() -> None:
    """The ``hil-run`` console script: :func:`main`, its result the exit status
    (:func:`~hil.cli.common.exit_process`); SIGTERM stops it as Ctrl-C does."""
    raise_on_sigterm()
    exit_process(main())


if __name__ == "__main__":
    console()
