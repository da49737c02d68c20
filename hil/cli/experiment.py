"""``hil-run experiment paper``: reproduce the paper in one command (see :mod:`paper`);
``hil-run experiment hil-error``: the HIL-vs-simulation error budget
(:mod:`paper.hil_error`)."""

from __future__ import annotations

import argparse
import datetime as _dt
import math
import sys
from pathlib import Path

from can_protocol.bus_options import CanBusOptions, add_bus_options
from hil.config import RunConfig
from hil.errors import ConfigError
from paper.experiment import Options, run_paper
from paper.hil_error import ErrorOptions, run_hil_error

NAME = "experiment"


def add_subparser(subparsers: argparse._SubParsersAction,
                  parent: argparse.ArgumentParser) -> None:
    """Register ``experiment`` and its options."""
    p = subparsers.add_parser(NAME, parents=[parent],
                              description="Reproduce the paper: Table 3, Figs. 4, 6, 10-12, "
                                          "7-8 and control flutter, in one report.")
    p.add_argument("name", choices=("paper", "hil-error"),
                   help="the experiment: paper, or hil-error (the HIL-vs-simulation error "
                        "budget, cause by cause)")
    p.add_argument("--out", type=Path, help="run folder (default runs/<time>_paper)")
    p.add_argument("--rt-duration", type=float,
                   help="cap every real-time run at this many seconds (default: full runs, "
                        "5 s bump and 60 s class C)")
    p.add_argument("--c-duration", type=float, default=60.0,
                   help="class C road length offline [s] (default 60)")
    p.add_argument("--quick", action="store_true",
                   help="short version: 20 s class C, 9 Fig. 4 points, real-time runs <= 10 s")
    p.add_argument("--skip-realtime", action="store_true", help="no real-time (HIL) runs")
    p.add_argument("--skip-fig4", action="store_true", help="no Fig. 4 sweep (paper)")
    p.add_argument("--skip-mr-rig", action="store_true", help="no MR characterization (paper)")
    p.add_argument("--seed", type=int, default=0, help="class C road seed (default 0)")
    p.add_argument("--processes", type=int, default=Options.processes,
                   help=f"worker processes for Fig. 4 (default {Options.processes}; paper)")
    add_bus_options(p, "CAN bus of the real-time runs (python-can's options, as for a run)")
    p.add_argument("--publish", type=Path, default=None, metavar="DOCS",
                   help="also copy the report into this docs folder (an explicit step; by "
                        "default the report stays in --out)")
    p.set_defaults(func=run)


#: Options of ``experiment paper`` only (``hil-error`` runs no Fig. 4 sweep, no MR rig and
#: writes no report to publish): refused with ``hil-error``.
#: (Their defaults are :class:`~paper.experiment.Options`'.)
PAPER_ONLY = (("skip_fig4", "--skip-fig4"), ("skip_mr_rig", "--skip-mr-rig"),
              ("processes", "--processes"), ("publish", "--publish"))


def _refuse_what_does_not_apply(args: argparse.Namespace, bus: CanBusOptions) -> None:
    """ConfigError (one line) for an option the chosen experiment would ignore."""
    if args.name == "hil-error":
        given = [flag for key, flag in PAPER_ONLY
                 if getattr(args, key) != getattr(Options, key)]
        if given:
            verb = "apply" if len(given) > 1 else "applies"
            raise ConfigError(f"{', '.join(given)} {verb} to experiment paper, not hil-error")
    if args.rt_duration is not None and not (args.rt_duration > 0
                                             and math.isfinite(args.rt_duration)):
        raise ConfigError("--rt-duration must be > 0 s")
    if args.skip_realtime and (args.rt_duration is not None or bus.given()):
        raise ConfigError("--rt-duration and the bus options apply to the real-time runs; "
                          "--skip-realtime runs none")


def options_from_args(args: argparse.Namespace) -> Options | ErrorOptions:
    """The settings ``experiment NAME`` runs with (durations s); ConfigError for an option
    that does not apply to it."""
    bus = CanBusOptions.from_namespace(args)
    _refuse_what_does_not_apply(args, bus)
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    out = Path(args.out or Path("runs") / f"{stamp}_{args.name}")
    extra = RunConfig.bus_fields(bus)  # python-can's options
    if args.name == "hil-error":
        return ErrorOptions(out=out, c_duration=20.0 if args.quick else args.c_duration,
                            rt_duration=args.rt_duration or (10.0 if args.quick else None),
                            skip_realtime=args.skip_realtime, seed=args.seed, rt_extra=extra)
    argv = list(getattr(args, "argv", []))
    opts = Options(out=out, rt_duration=args.rt_duration, c_duration=args.c_duration,
                   argv=argv[argv.index(NAME) + 1:] if NAME in argv else argv,
                   quick=args.quick, skip_realtime=args.skip_realtime, seed=args.seed,
                   processes=max(1, args.processes), skip_fig4=args.skip_fig4,
                   skip_mr_rig=args.skip_mr_rig, publish=args.publish, rt_extra=extra)
    return opts.apply_quick() if args.quick else opts


def run(args: argparse.Namespace) -> int:
    """``hil-run experiment NAME``; 1 when a sub-run failed, else 0."""
    opts = options_from_args(args)
    if isinstance(opts, ErrorOptions):
        return _run_hil_error(opts)
    results = run_paper(opts)
    failed = [f"{col}/{road}/{ctl}" for col, by_road in results["runs"].items()
              for road, by_ctl in by_road.items() for ctl, r in by_ctl.items() if "error" in r]
    if failed:
        print(f"hil-run experiment: {len(failed)} sub-run(s) failed: {', '.join(failed)}",
              file=sys.stderr)
        return 1
    return 0


def _run_hil_error(opts: ErrorOptions) -> int:
    results = run_hil_error(opts)
    failed = [f"{road}/{key}" for road, rows in results["roads"].items()
              for key, row in rows.items() if "error" in row]
    if failed:
        print(f"hil-run experiment: {len(failed)} run(s) failed: {', '.join(failed)}",
              file=sys.stderr)
        return 1
    return 0
