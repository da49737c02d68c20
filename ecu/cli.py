"""``ecu-run``: the suspension ECU as its own process on a python-can bus.

::

    ecu-run --interface udp_multicast --channel 239.74.163.2 --controller mixed
    ecu-run -i socketcan -c vcan0 --controller sh-add --sensors ideal --rate 200

The bus options are python-can's own (``--interface``, ``--channel``, ``--bitrate``, ``--fd``,
``--data-bitrate``, ``--timing``, ``--bus-kwargs``); left out, they come from python-can's
config file or environment (``CAN_INTERFACE``, ``CAN_CHANNEL``, ``CAN_CONFIG``, ...). One the
interface cannot take is refused in one line (exit 2); with ``--fd`` every frame the ECU sends
is a CAN FD frame (bit rate switch when the data phase is faster). Prints ``ecu-run: ready
on <interface> <channel>`` once the bus is open; SIGINT/SIGTERM sends a last EcuStatus,
prints one summary line and exits 0.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import signal
import sys
from collections.abc import Sequence
from pathlib import Path

from can_protocol import CanProtocolError, FrameCodec, load_database
from can_protocol.bus_options import CanBusOptions, add_bus_options, node_options, open_checked
from can_protocol.errors import OneLineErrorParser
from can_protocol.secoc import SecOc, add_readable_key_option, key_of_options
from ecu.core import EcuCore
from ecu.errors import EcuError, ParameterError
from ecu.factory import build_core
from ecu.node import EcuNode, NodeConfig
from ecu.params import SuspensionParams
from ecu.timing import EcuTiming
from rt_process import prepare_realtime

PROG = "ecu-run"
#: the highest SCHED_FIFO priority (99 on Linux)
FIFO_MAX = os.sched_get_priority_max(os.SCHED_FIFO) if hasattr(os, "SCHED_FIFO") else 99


class _Stop(Exception):
    """Raised by the signal handler to end a blocking receive."""


def _add_control_arguments(ecu: argparse._ArgumentGroup) -> None:
    """Control law, velocity source and nominal tick rate [Hz]."""
    ecu.add_argument("--controller", default="mixed", help="control law (default: mixed)")
    ecu.add_argument(
        "--sensors",
        choices=("estimated", "ideal"),
        default="estimated",
        help="estimate velocities, or use SensorsTrueVel (default: estimated)",
    )
    ecu.add_argument(
        "--rate",
        type=float,
        default=1000.0,
        help="nominal tick [Hz], the estimator's dt = 1/rate (default: 1000)",
    )
    ecu.add_argument(
        "--compute-delay-ms", type=float, default=0.0, metavar="MS",
        help="hold each command this long before it is sent [ms] (default: 0)",
    )
    ecu.add_argument(
        "--period-ms", type=float, default=None, metavar="MS",
        help="run the control task on the ECU's own clock with this period [ms], on the "
             "newest sample (default: answer each Sensors frame)",
    )
    ecu.add_argument(
        "--vehicle", action="append", type=_name_value, default=[], metavar="NAME=VALUE",
        help="vehicle parameter (SI) of the plant the ECU controls, repeatable: "
             + ", ".join(f.name for f in dataclasses.fields(SuspensionParams)),
    )
    ecu.add_argument(
        "--law-option", action="append", type=_name_value, default=[], metavar="NAME=VALUE",
        help="an option of the control law, repeatable (e.g. alpha=12 for sh-add [rad/s])",
    )


def _add_failsafe_arguments(ecu: argparse._ArgumentGroup) -> None:
    """Failsafe current [A], watchdog timeout [ms] and failsafe command period [ms]."""
    ecu.add_argument(
        "--failsafe-current",
        type=float,
        default=1.0,
        metavar="A",
        help="coil current commanded in failsafe [A] (default: 1.0)",
    )
    ecu.add_argument(
        "--watchdog-ms",
        type=float,
        default=20.0,
        help="failsafe after this long without a valid Sensors frame (default: 20)",
    )
    ecu.add_argument(
        "--failsafe-period-ms",
        type=float,
        default=10.0,
        help="period of the failsafe commands [ms] (default: 10)",
    )


def _add_model_file_arguments(ecu: argparse._ArgumentGroup) -> None:
    """MR model coefficient file, CAN database, and the ideal-damper switch."""
    ecu.add_argument(
        "--coefficients",
        type=Path,
        default=None,
        metavar="FILE",
        help="MR model coefficient file (default: the shipped one)",
    )
    ecu.add_argument(
        "--dbc", type=Path, default=None, metavar="FILE",
        help="CAN database (default: the shipped can_protocol/suspension.dbc)",
    )
    ecu.add_argument(
        "--secoc", type=Path, default=None, metavar="KEYFILE",
        help="authenticated CAN FD frames (AUTOSAR SecOC, AES-128 CMAC) with the key in "
             "KEYFILE (32 hex digits on one line, readable by its owner only); frames "
             "without a valid MAC are refused",
    )
    add_readable_key_option(ecu)
    ecu.add_argument(
        "--no-mr-model",
        action="store_true",
        help="ideal damper: command 0 A, only c_demand is meaningful",
    )


def _add_process_arguments(ecu: argparse._ArgumentGroup) -> None:
    """Real-time scheduling, the JSON summary file and tracebacks."""
    ecu.add_argument(
        "--realtime", type=int, default=0, metavar="PRIORITY",
        help="SCHED_FIFO at this priority, mlockall, frozen GC (0: off, the default)",
    )
    ecu.add_argument(
        "--receive-spin-us", type=float, default=None, metavar="US",
        help="poll the bus this long before and after each Sensors frame is due instead of "
             "blocking, so that the sender need not wake this process [us] (default with "
             "--realtime: 15 %% of the period, at most 100; without: 0, always block)",
    )
    ecu.add_argument(
        "--summary", type=Path, default=None, metavar="FILE", help="also write the summary as JSON"
    )
    ecu.add_argument("--debug", action="store_true", help="show tracebacks")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``ecu-run``: python-can's bus options, then the ECU group."""
    parser = OneLineErrorParser(prog=PROG, description=__doc__.splitlines()[0])
    add_bus_options(parser, "CAN bus (python-can's options; left out: its config file and "
                            "CAN_* environment)")
    ecu = parser.add_argument_group("ECU")
    _add_control_arguments(ecu)
    _add_failsafe_arguments(ecu)
    _add_model_file_arguments(ecu)
    _add_process_arguments(ecu)
    return parser


def _name_value(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    try:
        number = float(value)
    except ValueError:
        number = None
    if not sep or not name or number is None:
        raise argparse.ArgumentTypeError(f"give NAME=NUMBER, got '{text}'")
    return name, number


def _build_core(args: argparse.Namespace) -> EcuCore:
    known = {f.name for f in dataclasses.fields(SuspensionParams)}
    unknown = [k for k, _v in args.vehicle if k not in known]
    if unknown:
        raise ParameterError(f"unknown vehicle parameter(s) {', '.join(unknown)}; choose from "
                             f"{', '.join(sorted(known))}")
    return build_core(
        args.controller,
        args.sensors,
        params=SuspensionParams(**dict(args.vehicle)),
        coefficients=args.coefficients,
        with_mr_model=not args.no_mr_model,
        law_options=dict(args.law_option),
    )


def _receive_spin(args: argparse.Namespace) -> float | None:
    """The node's ``receive_spin`` [s]: the option's, else its own default for a real-time
    process (pinned, SCHED_FIFO: the poll meets the frame) and 0 for another (a process the
    OS schedules among others would mostly poll in vain)."""
    if args.receive_spin_us is not None:
        return args.receive_spin_us * 1e-6
    return None if args.realtime else 0.0


@dataclasses.dataclass(frozen=True)
class EcuSetup:
    """What ``ecu-run`` builds from its options before it opens the bus."""

    config: NodeConfig
    core: EcuCore
    secoc: SecOc | None
    options: CanBusOptions
    codec: FrameCodec


def setup_from_args(args: argparse.Namespace) -> EcuSetup:
    """The node's settings, core, SecOC, bus options and codec of ``args``; raises
    EcuError, CanProtocolError, ValueError or OSError for a value it refuses."""
    if not 0 <= args.realtime <= FIFO_MAX:
        raise ValueError(f"--realtime takes a SCHED_FIFO priority 1..{FIFO_MAX}, or 0 for "
                         f"off (got {args.realtime})")
    if args.coefficients is not None and args.no_mr_model:
        raise ValueError("--coefficients does not apply with --no-mr-model (no MR model is "
                         "used)")
    config = NodeConfig(
        sensors=args.sensors,
        rate=args.rate,
        failsafe_current=args.failsafe_current,
        watchdog=args.watchdog_ms / 1000.0,
        failsafe_period=args.failsafe_period_ms / 1000.0,
        timing=EcuTiming(compute_delay=args.compute_delay_ms / 1000.0,
                         period=None if args.period_ms is None else args.period_ms / 1000.0),
        receive_spin=_receive_spin(args),
    )
    core = _build_core(args)
    if args.failsafe_current > core.params.i_max:  # CurrentCommand could not carry it
        raise ParameterError(f"--failsafe-current {args.failsafe_current:g} A is above the "
                             f"damper's i_max {core.params.i_max:g} A (--vehicle i_max=A)")
    key = key_of_options(args.secoc, args.secoc_readable_key_ok)
    # python-can's options and configuration; secured frames are CAN FD
    options = node_options(CanBusOptions.from_namespace(args), args.secoc is not None)
    codec = FrameCodec(load_database(args.dbc) if args.dbc else None,
                       frame_format=options.frame_format())
    return EcuSetup(config, core, SecOc(key) if key is not None else None, options, codec)


def run_summary(node: EcuNode, setup: EcuSetup, args: argparse.Namespace,
                realtime_notes: Sequence[str] = ()) -> dict:
    """The ``--summary`` file: the node's counts, the bus, and the options it ran with
    (SI units; the key file's path, never the key; with ``--realtime``, what of it was
    applied: ``realtime_notes``)."""
    c = setup.config
    options = {
        "sensors": c.sensors, "rate_hz": c.rate, "failsafe_current_a": c.failsafe_current,
        "watchdog_s": c.watchdog, "failsafe_period_s": c.failsafe_period,
        "receive_spin_s": node.receive_spin, "realtime_priority": args.realtime,
        "realtime_notes": list(realtime_notes),
        "dbc": None if args.dbc is None else str(args.dbc),
        "coefficients": None if args.coefficients is None else str(args.coefficients),
        "secoc_key_file": None if args.secoc is None else str(args.secoc),
    }
    return {**node.summary(), "bus": setup.options.to_json(), "options": options}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ecu-run``; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.receive_spin_us is not None and not args.receive_spin_us >= 0:  # also NaN
        parser.error(f"--receive-spin-us must be >= 0 us (got {args.receive_spin_us:g})")
    stop = {"flag": False}
    node: EcuNode | None = None

    def _on_signal(signum: int, frame: object) -> None:
        stop["flag"] = True
        if node is not None and node.waiting:  # idle in recv: leave it now, not at timeout
            raise _Stop

    try:
        setup = setup_from_args(args)
        options = setup.options
        bus = open_checked(options)
    except (EcuError, CanProtocolError, ValueError, OSError) as exc:
        if args.debug:
            raise
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)
    node = EcuNode(bus, setup.codec, setup.core, setup.config, secoc=setup.secoc)
    notes = prepare_realtime(cpu=None, priority=args.realtime) if args.realtime > 0 else []
    for note in notes:
        print(f"{PROG}: real time: {note}", file=sys.stderr, flush=True)
    try:
        print(f"{PROG}: parameters {json.dumps(setup.core.parameters())}", flush=True)
        print(f"{PROG}: ready on {options.interface} {options.channel}"
              + (" (CAN FD)" if options.fd else ""), flush=True)
        try:
            node.run(lambda: stop["flag"])
        except _Stop:
            pass
        node.shutdown()
    finally:
        bus.shutdown()
    print(node.summary_line(), flush=True)
    if args.summary:
        summary = run_summary(node, setup, args, notes)
        args.summary.write_text(json.dumps(summary, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
