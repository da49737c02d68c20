"""``hil-run replay RUN_FOLDER``: feed a recorded run's sensor frames to an ECU and compare
its commands with the recorded ones, frame by frame. Exit code 0 when identical or within
the tolerances given, 1 when different, 2 on an error."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from can_protocol.bus_options import CanBusOptions, add_bus_options
from hil.errors import ConfigError
from hil.record.recovery import recover_if_killed
from hil.replay.compare import TOLERANT_SIGNALS, exit_code
from hil.replay.session import ECU_KINDS, replay_run

NAME = "replay"


def _tolerance(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    try:
        number = float(value)
    except ValueError:
        number = math.nan
    if not sep or not name or math.isnan(number):
        raise argparse.ArgumentTypeError(f"--tolerance takes SIGNAL=VALUE, got '{text}'")
    return name, number


def add_subparser(subparsers: argparse._SubParsersAction,
                  parent: argparse.ArgumentParser) -> None:
    """Register ``replay`` and its options."""
    p = subparsers.add_parser(NAME, parents=[parent],
                              description=__doc__.split(": ", 1)[1].replace("\n", " "))
    p.add_argument("run_folder", type=Path, help="folder of a real-time run (summary.json, "
                                                  "candump.log or trace.mf4)")
    p.add_argument("--ecu", default="in-process", choices=ECU_KINDS,
                   help="the ECU's code in this process on the recorded clock (default), or "
                        "an ECU already running on the bus")
    p.add_argument("--controller", help="replay to another control law (in-process)")
    p.add_argument("--tolerance", action="append", type=_tolerance, default=[],
                   metavar="SIGNAL=VALUE",
                   help="accepted difference, repeatable: "
                        + ", ".join(f"{k} [{u}]" for k, u in TOLERANT_SIGNALS.items()))
    p.add_argument("--trace", type=Path,
                   help="the trace to replay (default: candump.log, else trace.mf4)")
    p.add_argument("--out", type=Path,
                   help="folder of its own for replay.json and replay.csv (default: a new "
                        "<run>_replay beside the run; one that is not empty is refused "
                        "unless --overwrite)")
    p.add_argument("--overwrite", action="store_true",
                   help="with --out: remove the folder's old contents first")
    p.add_argument("--no-rt-setup", action="store_true",
                   help="with --ecu external: send without SCHED_FIFO and mlockall "
                        "(refused in-process)")
    add_bus_options(p, "CAN bus of an external ECU (python-can's options; left out: python-can's "
                       "config file and CAN_* environment, else vcan0 or UDP multicast's "
                       "default group; CAN FD when the trace holds CAN FD frames)")
    p.set_defaults(func=run)


def _print(report: dict) -> None:
    print(f"{report['sensor_frames']} Sensors frames; answered: recorded "
          f"{report['answered']['recorded']}, replayed {report['answered']['replayed']} "
          f"({report['missing_in_replay']} missing, {report['extra_in_replay']} extra, "
          f"{report['differing']} differing)")
    for name, unit in TOLERANT_SIGNALS.items():
        d = report["largest_difference"][name]
        where = f" at t = {d['t_s']:.3f} s (Sensors frame {d['sensor_frame']})" \
            if d["sensor_frame"] is not None else ""
        print(f"  largest difference in {name}: {d['value']:.6g} {unit}{where}")
    first = report["first_mismatch"]
    if first:
        print(f"first mismatch at t = {first['t_s']:.3f} s (Sensors frame "
              f"{first['sensor_frame']}, counter {first['sensor_counter']}) in "
              f"{', '.join(first['differs_in'])}: recorded {first['recorded']}, replayed "
              f"{first['replayed']}")
    print(f"replay {report['verdict']} ({report['controller']} against the recorded "
          f"{report['recorded_controller']}); report: {report['report']}")


def run(args: argparse.Namespace) -> int:
    """``hil-run replay`` with parsed options."""
    bus = CanBusOptions.from_namespace(args)
    if args.ecu != "external" and bus.given():
        raise ConfigError("the bus options apply to --ecu external; an in-process replay "
                          "opens no bus")
    if args.ecu != "external" and args.no_rt_setup:
        raise ConfigError("--no-rt-setup applies to --ecu external; an in-process replay "
                          "runs on the recorded clock, without real-time setup")
    recover_if_killed(args.run_folder)  # a killed run's folder is closed first, saying so
    report = replay_run(args.run_folder, ecu=args.ecu, controller=args.controller,
                        tolerances=dict(args.tolerance), trace=args.trace, bus_options=bus,
                        out=args.out, overwrite=args.overwrite, realtime=not args.no_rt_setup)
    _print(report)
    return exit_code(report)
