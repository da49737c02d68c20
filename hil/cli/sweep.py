"""``hil-run sweep SWEEP.toml --out DIR``: every combination of a grid of offline runs, on a
local Dask cluster (one worker per core) or an existing one (``--scheduler``), into one table.

The sweep file's keys are the options of ``hil-run --offline`` (read here from its own
parser), and each run is what that command makes of the same options: the table's
``command`` column is the command line that repeats a row.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

from hil.cli.run import add_arguments, config_from_args
from hil.config import RunConfig
from hil.errors import ConfigError
from hil.record.metrics import METRIC_KEYS
from hil.record.verdict import EXIT_USER_STOP
from sweep.cluster import check_workers
from sweep.errors import SweepFileError
from sweep.figures import change_heatmap, comfort_vs_road_holding
from sweep.plan import plan_sweep
from sweep.runner import SweepResult, run_sweep
from sweep.spec import RunOption, RunPoint, SweepSpec, read_sweep

NAME = "sweep"
#: The option groups of ``hil-run`` a sweep may set, and the single options beside them.
SWEEP_GROUPS = ("road", "controller and plant")
SINGLE_OPTIONS = ("rate", "compare")
#: --check does not run; --set and --law-option are the [set] and [law] tables.
LEFT_OUT = ("check", "set", "law_option")
NAMED_FLAGS = {"set": "--set", "law": "--law-option"}
DEFAULT_METRIC = "body_acc_rms"  # the heatmap's metric unless --metric
KINDS = {float: "float", int: "int", Path: "path", None: "str"}


class _RaisingParser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        raise SweepFileError(f"hil-run would refuse this run: {message}")


def _run_parser() -> argparse.ArgumentParser:
    parser = _RaisingParser(add_help=False)
    add_arguments(parser)
    return parser


def _keyed_actions(parser: argparse.ArgumentParser
                   ) -> Iterator[tuple[str, str, str, argparse.Action]]:
    """(group title, key, flag, action) of every long option: ``--road-class`` is
    ``road_class``."""
    for group in parser._action_groups:
        for action in group._group_actions:
            flag = next((s for s in action.option_strings if s.startswith("--")), None)
            if flag:
                yield group.title, flag[2:].replace("-", "_"), flag, action


def run_options(parser: argparse.ArgumentParser | None = None) -> dict[str, RunOption]:
    """The options of an offline run a sweep file may give, by key, from ``hil-run``'s own
    parser."""
    out: dict[str, RunOption] = {}
    for title, key, flag, action in _keyed_actions(parser or _run_parser()):
        if key in LEFT_OUT or not (title in SWEEP_GROUPS or key in SINGLE_OPTIONS):
            continue
        if action.nargs == 0 or action.type not in KINDS:
            raise TypeError(f"the sweep cannot give {flag} (a {type(action).__name__})")
        out[key] = RunOption(key, flag, KINDS[action.type],
                             tuple(action.choices) if action.choices else None)
    return out


def road_keys(parser: argparse.ArgumentParser | None = None) -> set[str]:
    """The keys of the road options (the road conditions, as against the design)."""
    return {key for title, key, _flag, _action in _keyed_actions(parser or _run_parser())
            if title == "road"}


def _text(value: object) -> str:
    if isinstance(value, bool):
        return "1" if value else "0"
    return repr(value) if isinstance(value, float) else str(value)


class CommandLineRuns:
    """Makes each run point what ``hil-run --offline`` makes of the same options."""

    def __init__(self) -> None:
        self.parser = _run_parser()
        self.options = run_options(self.parser)

    def __call__(self, point: RunPoint) -> tuple[list[str], RunConfig]:
        """The command-line options of ``point`` and the RunConfig they make."""
        argv = ["--offline"]
        for key, value in point.options.items():
            argv += [self.options[key].flag, _text(value)]
        if "compare" not in point.options:
            argv += ["--compare", "none"]  # the grid's own passive runs are the reference
        for table, values in point.named.items():
            for name, value in values.items():
                argv += [NAMED_FLAGS[table], f"{name}={_text(value)}"]
        config = config_from_args(self.parser.parse_args(argv))
        return argv, replace(config, plots=False, quiet=True)


def add_subparser(subparsers: argparse._SubParsersAction,
                  parent: argparse.ArgumentParser) -> None:
    """Register ``sweep`` and its options."""
    p = subparsers.add_parser(NAME, parents=[parent],
                              description=__doc__.split("\n\n")[0])
    p.add_argument("file", type=Path,
                   help="the sweep file (TOML: [grid], [fixed], [set], [law])")
    p.add_argument("--out", type=Path, required=True,
                   help="the sweep's folder; the same folder again resumes the sweep")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int,
                       help="local worker processes (default: one per core)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on the Dask cluster at tcp://HOST:PORT instead")
    p.add_argument("--keep-runs", action="store_true",
                   help="keep each run's channels too (default: its summary.json only)")
    p.add_argument("--heatmap", metavar="X,Y", help="the heatmap's two grid axes (default: "
                   "the first two with several values, controller aside)")
    p.add_argument("--metric", default=DEFAULT_METRIC, choices=tuple(METRIC_KEYS),
                   help=f"the heatmap's metric (default {DEFAULT_METRIC})")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.set_defaults(func=main)


def _refuse_figure_options(args: argparse.Namespace) -> None:
    """--heatmap and --metric shape a figure: with --no-figures there is none (ConfigError)."""
    if args.no_figures and (args.heatmap or args.metric != DEFAULT_METRIC):
        raise ConfigError("--heatmap and --metric choose the heatmap's axes and metric; "
                          "--no-figures draws none")


def heatmap_axes(spec: SweepSpec, chosen: str | None) -> tuple[str, str] | None:
    """The heatmap's (x, y) axes: ``chosen`` ("X,Y", checked), else the first two grid axes
    with several values other than controller; None when there are not two."""
    values = spec.axis_values
    if chosen:
        names = [n.strip() for n in chosen.split(",")]
        bad = [n for n in names if n not in values]
        if len(names) != 2 or bad:
            raise SweepFileError(f"--heatmap takes two grid axes X,Y of {', '.join(values)} "
                                 f"(got '{chosen}')")
        return names[0], names[1]
    several = [n for n, v in values.items() if n != "controller" and len(v) > 1]
    return (several[0], several[1]) if len(several) >= 2 else None


def draw_figures(spec: SweepSpec, result: SweepResult, heatmap: tuple[str, str] | None,
                 metric: str) -> list[Path]:
    """The comfort / road holding figure and the heatmap, where the table allows them."""
    out = []
    path = comfort_vs_road_holding(result.rows, spec.axes, road_keys(),
                                   result.out / "comfort_vs_road_holding.png")
    out += [path] if path else []
    if heatmap:
        path = change_heatmap(result.rows, spec.axis_values, *heatmap, metric,
                              result.out / "change_heatmap.png")
        out += [path] if path else []
    return out


def main(args: argparse.Namespace) -> int:
    """``hil-run sweep``: 0 when every run finished with its own summary, 1 when some
    failed, 130 when interrupted at any moment (the table holds what finished, and the
    line after it says how to resume)."""
    result = None
    try:
        check_workers(args.workers)
        _refuse_figure_options(args)
        spec = read_sweep(args.file, run_options())
        heatmap = heatmap_axes(spec, args.heatmap)
        plan = plan_sweep(spec, CommandLineRuns())
        result = run_sweep(plan, args.out, workers=args.workers, scheduler=args.scheduler,
                           keep_runs=args.keep_runs)
        _print_result(result)
        if result.status == "interrupted":
            return _interrupted(args, result)
        if result.stopped_in_write_up:
            return _interrupted(args, result, figures=True)
        figures = [] if args.no_figures or not result.rows else draw_figures(
            spec, result, heatmap, args.metric)
    except KeyboardInterrupt:
        return _interrupted(args, result, figures=result is not None)
    for path in figures:
        print(f"  {path}")
    return 1 if result.failed else 0


def _print_result(result: SweepResult) -> None:
    rate = f", {result.runs_per_s:.2f} runs/s" if result.runs_per_s else ""
    print(f"sweep {result.status}: {len(result.rows)}/{result.total} runs in the table "
          f"({result.failed} failed; {result.ran} ran now in {result.wall_s:.1f} s{rate})")
    for path in [result.files["parquet"], result.files["csv"]]:
        print(f"  {path}")


def _interrupted(args: argparse.Namespace, result: SweepResult | None,
                 figures: bool = False) -> int:
    """Say what an interrupted sweep kept and the command that resumes it; exit 130."""
    command = shlex.join(["hil-run", *getattr(args, "argv", ["sweep", str(args.file), "--out",
                                                              str(args.out)])])
    if result is None:
        kept = "before its runs started (" + (
            "the table of the last session is kept" if (args.out / "results.csv").is_file()
            else "no table yet") + ")"
    elif figures:
        kept = "after its runs (the table is whole; the figures may not all be drawn)"
    else:
        kept = f"with {len(result.rows)}/{result.total} runs in the table"
    print(f"sweep interrupted {kept}; resume with: {command}", file=sys.stderr)
    return EXIT_USER_STOP
