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
    p.add_argument("--skip-fig4", action="store_true", help="no Fig. 4 sweep")
    p.add_argument("--skip-mr-rig", action="store_true", help="no MR characterization")
    p.add_argument("--seed", type=int, default=0, help="class C road seed (default 0)")
    p.add_argument("--processes", type=int, default=2, help="worker processes for Fig. 4")
    add_bus_options(p, "CAN bus of the real-time runs (python-can's options, as for a run)")
    p.add_argument("--publish", type=Path, default=None, metavar="DOCS",
                   help="also copy the report into this docs folder (an explicit step; by "
                        "default the report stays in --out)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """``hil-run experiment NAME``; 1 when a sub-run failed, else 0."""
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    out = args.out or Path("runs") / f"{stamp}_{args.name}"
    extra = RunConfig.bus_fields(CanBusOptions.from_namespace(args))  # python-can's options
    if args.name == "hil-error":
        return _run_hil_error(args, Path(out), extra)
    publish = args.publish
    opts = Options(out=Path(out), rt_duration=args.rt_duration, c_duration=args.c_duration,
                   argv=list(args.argv[args.argv.index(NAME) + 1:]),
                   quick=args.quick, skip_realtime=args.skip_realtime, seed=args.seed,
                   processes=max(1, args.processes), skip_fig4=args.skip_fig4,
                   skip_mr_rig=args.skip_mr_rig, publish=publish, rt_extra=extra)
    if args.quick:
        opts = opts.apply_quick()
    if opts.rt_duration is not None and not (opts.rt_duration > 0 and math.isfinite(
            opts.rt_duration)):
        print("hil-run experiment: error: --rt-duration must be > 0 s", file=sys.stderr)
        return 2
    results = run_paper(opts)
    failed = [f"{col}/{road}/{ctl}" for col, by_road in results["runs"].items()
              for road, by_ctl in by_road.items() for ctl, r in by_ctl.items() if "error" in r]
    if failed:
        print(f"hil-run experiment: {len(failed)} sub-run(s) failed: {', '.join(failed)}",
              file=sys.stderr)
        return 1
    return 0


def _run_hil_error(args: argparse.Namespace, out: Path, extra: dict) -> int:
    opts = ErrorOptions(out=out, c_duration=20.0 if args.quick else args.c_duration,
                        rt_duration=args.rt_duration or (10.0 if args.quick else None),
                        skip_realtime=args.skip_realtime, seed=args.seed, rt_extra=extra)
    results = run_hil_error(opts)
    failed = [f"{road}/{key}" for road, rows in results["roads"].items()
              for key, row in rows.items() if "error" in row]
    if failed:
        print(f"hil-run experiment: {len(failed)} run(s) failed: {', '.join(failed)}",
              file=sys.stderr)
        return 1
    return 0
