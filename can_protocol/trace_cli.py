"""``can-trace``: inspect a CAN trace written in candump's log format (or asc/blf/csv/trc).

::

    can-trace decode LOG [--csv out.csv]     table of physical values and E2E status per frame
    can-trace stats LOG [--json]             per-ID count, cycle time mean/jitter, E2E errors,
                                             marks of a second sender
    can-trace plot LOG SIGNAL... -o out.png  plot signals (Message.signal or a unique name)
    can-trace secoc-dbc OUT.dbc              the DBC of the SecOC CAN FD frames, for tools

``--dbc FILE`` selects another database (default: the shipped ``suspension.dbc``).
``--secoc KEYFILE`` verifies the MAC and freshness of secured frames (without it they are read
from their authentic part, unverified). ``stats`` also counts the refusals a bench logged
beside the trace (``LOG`` with the suffix ``.rejected.csv``), per ID and reason.
Errors (a file that is not a trace, a bad key file, ...) end as one line
``can-trace: error: ...`` and exit status 2 (``--debug``: traceback).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence

from can_protocol.codec import load_database
from can_protocol.errors import CanProtocolError, OneLineErrorParser
from can_protocol.secoc import add_readable_key_option, key_of_options, secured_database
from can_protocol.trace import (
    decode_trace,
    iter_table,
    plot_signals,
    read_rejects,
    read_trace,
    rejects_path,
    trace_stats,
    write_csv,
)

PROG = "can-trace"


def _load_db(args: argparse.Namespace):
    return load_database(args.dbc)  # a missing or bad file: one CanProtocolError naming it


def _key(args: argparse.Namespace) -> bytes | None:
    return key_of_options(args.secoc or None, args.secoc_readable_key_ok)


def _cmd_decode(args: argparse.Namespace) -> int:
    db = _load_db(args)
    rows = decode_trace(read_trace(args.log), db, _key(args))
    if args.csv:
        write_csv(rows, args.csv)
        print(f"{PROG}: wrote {len(rows)} frames to {args.csv}")
    else:
        for line in iter_table(rows):
            print(line)
    return 0


def _ms(x: float) -> str:
    return "-" if math.isnan(x) else f"{1000 * x:.3f}"


def _cmd_stats(args: argparse.Namespace) -> int:
    db = _load_db(args)
    messages = read_trace(args.log)
    stats = trace_stats(messages, db, _key(args), read_rejects(rejects_path(args.log)))
    if args.json:
        print(json.dumps({f"{k:03X}": v.as_dict() for k, v in stats.items()}, indent=2))
        return 0
    print(f"{len(messages)} frames, {len(stats)} IDs")
    print(
        f"{'ID':>3}  {'message':<15} {'count':>7} {'nominal':>8} {'mean':>8} {'jitter':>8} "
        f"{'min':>8} {'max':>8} {'gaps':>5} {'lost':>5} {'repeat':>6} {'crc':>5} {'len':>4}"
        f" {'secoc':>6} {'bad':>4}"
    )
    print(f"{'':>3}  {'':<15} {'':>7} {'[ms]':>8} {'[ms]':>8} {'[ms]':>8} {'[ms]':>8} {'[ms]':>8}")
    for can_id, st in stats.items():
        nominal = "-" if st.nominal_cycle is None else _ms(st.nominal_cycle)
        print(
            f"{can_id:03X}  {st.name or '?':<15} {st.count:>7} {nominal:>8} {_ms(st.cycle_mean):>8}"
            f" {_ms(st.cycle_std):>8} {_ms(st.cycle_min):>8} {_ms(st.cycle_max):>8}"
            f" {st.counter_gaps:>5} {st.lost_frames:>5} {st.repeated:>6} {st.crc_errors:>5}"
            f" {st.wrong_length:>4} {st.secured:>6} {st.secoc_failures:>4}"
        )
    marked = {k: st.second_sender for k, st in stats.items() if st.second_sender}
    if marked:
        print("marks of a second sender (interleaved, duplicate counter, too fast, own ID):")
        for can_id, marks in marked.items():
            text = ", ".join(f"{m} {n}" for m, n in sorted(marks.items()))
            print(f"{can_id:03X}  {stats[can_id].name or '?':<15} {text}")
    refused = {k: st.rejected for k, st in stats.items() if st.rejected}
    if refused:
        print(f"refused by the bench ({rejects_path(args.log).name}):")
        for can_id, reasons in refused.items():
            text = ", ".join(f"{r} {n}" for r, n in sorted(reasons.items()))
            print(f"{can_id:03X}  {stats[can_id].name or '?':<15} {text}")
    return 0


def _cmd_secoc_dbc(args: argparse.Namespace) -> int:
    db = secured_database(_load_db(args))
    try:
        with open(args.output, "w") as fh:
            fh.write(db.as_dbc_string())
    except OSError as exc:
        raise CanProtocolError(f"cannot write {args.output}: {exc.strerror}") from None
    print(f"{PROG}: wrote {len(db.messages)} CAN FD messages to {args.output}")
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    db = _load_db(args)
    rows = decode_trace(read_trace(args.log), db, _key(args))
    out = plot_signals(rows, args.signals, args.output, db)
    print(f"{PROG}: wrote {out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (one subparser per command)."""
    parser = OneLineErrorParser(prog=PROG, description=__doc__.splitlines()[0])
    parser.add_argument("--dbc", default=None, help="DBC file (default: the shipped one)")
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    parser.add_argument("--secoc", metavar="KEYFILE",
                        help="verify SecOC frames with this key (32 hex digits on one line, "
                             "readable by its owner only)")
    add_readable_key_option(parser)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineErrorParser)

    p = sub.add_parser("decode", help="table of physical values per frame")
    p.add_argument("log", help="trace file (candump -L .log, or .asc/.blf/.csv/.trc)")
    p.add_argument("--csv", metavar="FILE", help="write a wide CSV instead of the table")
    p.set_defaults(func=_cmd_decode)

    p = sub.add_parser("stats", help="per-ID count, cycle time, counter gaps, CRC errors")
    p.add_argument("log")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_cmd_stats)

    p = sub.add_parser("plot", help="plot signals over time")
    p.add_argument("log")
    p.add_argument("signals", nargs="+", metavar="SIGNAL", help="Message.signal or signal")
    p.add_argument("-o", "--output", required=True, help="image file (png, pdf, svg)")
    p.set_defaults(func=_cmd_plot)

    p = sub.add_parser("secoc-dbc", help="write the DBC of the SecOC CAN FD frames")
    p.add_argument("output", help="DBC file to write")
    p.set_defaults(func=_cmd_secoc_dbc)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``can-trace``; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        _key(args)  # a key file that is refused is refused before any trace is read
        return int(args.func(args))
    except CanProtocolError as exc:
        if args.debug:
            raise
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. piped into head
        return 0


if __name__ == "__main__":
    sys.exit(main())
