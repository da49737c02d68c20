"""Trace inspection: read a CAN log, decode it to physical values, per-ID statistics, plots.

Reading uses python-can's readers (``can.LogReader``: candump ``.log``, ``.asc``, ``.blf``,
``.csv``, ``.trc`` by suffix; any other suffix is read as a candump log), decoding uses
cantools, and the E2E classification uses :class:`can_protocol.FrameCodec`. What is written
here is only what those tools lack: E2E status per frame, cycle-time and counter statistics,
SecOC frames (their authentic part, and with the key their MAC and freshness), the marks of
a second sender (:mod:`can_protocol.intrusion`, judged as the receiving node judges them),
and the refusals a bench logged beside its trace (``<log>.rejected.csv``).
"""

from __future__ import annotations

import csv
import math
import statistics
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can
import cantools

from can_protocol.codec import FrameCodec, load_database
from can_protocol.e2e import COUNTER_MODULO, E2EStatus
from can_protocol.errors import TraceError
from can_protocol.intrusion import Mark, SenderWatch
from can_protocol.secoc import AUTHENTIC_LENGTH, SECURED_LENGTH, SecOc

__all__ = [
    "IdStats",
    "TraceRow",
    "decode_trace",
    "iter_table",
    "plot_signals",
    "read_rejects",
    "read_trace",
    "rejects_path",
    "resolve_signal",
    "trace_stats",
    "write_csv",
]

_READER_SUFFIXES = {".log", ".asc", ".blf", ".csv", ".trc", ".mf4", ".db"}


def read_trace(path: str | Path) -> list[can.Message]:
    """All frames of a log file, in file order. Raises :class:`TraceError` (one line) when
    the file is missing, unreadable or not parsable."""
    p = Path(path)
    if not p.is_file():
        raise TraceError(f"cannot read {p}: no such file")
    out: list[can.Message] = []
    try:
        if p.suffix.lower() in _READER_SUFFIXES:
            reader: Any = can.LogReader(p)
        else:
            reader = can.CanutilsLogReader(p)
        with reader:
            for msg in reader:
                out.append(msg)
    except TraceError:
        raise
    except (ValueError, IndexError, TypeError, UnicodeDecodeError, OSError) as exc:
        detail = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise TraceError(
            f"cannot parse {p} after {len(out)} frame(s) (expected candump -L lines "
            f"'(timestamp) interface ID#DATA'): {detail}"
        ) from None
    except Exception as exc:  # python-can readers raise assorted errors on garbage
        raise TraceError(f"cannot parse {p}: {type(exc).__name__}: {exc}") from None
    if not out and p.stat().st_size and not _is_bus_logging(p):
        raise TraceError(f"{p} is not a CAN trace: no frame in it (give a candump -L log, "
                         ".asc/.blf/.csv/.trc, or MDF4 bus logging such as a run's trace.mf4; "
                         "a run's channels.mf4 holds its channels, not frames)")
    return out


def _is_bus_logging(path: Path) -> bool:
    """Whether an MDF4 file holds CAN bus logging (a trace with no frame yet is a trace)."""
    if path.suffix.lower() != ".mf4":
        return False
    from asammdf import MDF  # heavy; only for an MDF4 file without a frame

    with MDF(path) as mdf:
        return any(ch.name.startswith("CAN_DataFrame") for group in mdf.groups
                   for ch in group.channels)


def rejects_path(log: str | Path) -> Path:
    """The refusals logged beside a trace: ``candump.log`` -> ``candump.rejected.csv``."""
    return Path(log).with_suffix(".rejected.csv")


def read_rejects(path: str | Path) -> list[tuple[int, str]]:
    """``(ID, reason)`` of every refusal in a rejection log (empty when there is none)."""
    p = Path(path)
    if not p.is_file():
        return []
    out = []
    with open(p, newline="") as fh:
        for row in csv.DictReader(fh):
            try:
                out.append((int(row["id"].rstrip("x"), 16), row["reason"]))
            except (KeyError, ValueError, AttributeError):
                raise TraceError(f"{p}: not a rejection log (timestamp,id,message,reason)"
                                 ) from None
    return out


class _Authentic:
    """The authentic part of secured (SecOC) frames; with a key, their verdict too, judged
    against the frame's own timestamp."""

    def __init__(self, key: bytes | None):
        self._now_us = 0
        self.secoc = SecOc(key, clock_us=lambda: self._now_us) if key is not None else None

    def split(self, msg: can.Message) -> tuple[can.Message, str | None]:
        """(the classic frame to check, the SecOC verdict: None for a classic frame,
        ``"unverified"`` without a key)."""
        if not (msg.is_fd and len(msg.data) == SECURED_LENGTH):
            return msg, None
        classic = can.Message(timestamp=msg.timestamp, arbitration_id=msg.arbitration_id,
                              is_extended_id=msg.is_extended_id, channel=msg.channel,
                              data=bytes(msg.data[:AUTHENTIC_LENGTH]), check=False)
        if self.secoc is None:
            return classic, "unverified"
        self._now_us = int(msg.timestamp * 1e6)
        return classic, self.secoc.verify(msg).status.value


@dataclass
class TraceRow:
    """One decoded frame."""

    timestamp: float  # s, as in the log
    t: float  # s since the first frame
    channel: str
    arbitration_id: int
    name: str | None
    status: str  # an E2EStatus value, or "ERROR_FRAME"/"REMOTE"
    values: dict[str, float | int] = field(default_factory=dict)  # cantools' decoding
    secoc: str | None = None  # SecOC verdict of a secured frame (None: a classic frame)


def decode_trace(
    messages: Iterable[can.Message], db: cantools.database.can.Database | None = None,
    key: bytes | None = None,
) -> list[TraceRow]:
    """Physical values (cantools) and E2E status (FrameCodec) of every frame; a secured
    frame is read from its authentic part, and with the SecOC ``key`` verified."""
    db = db if db is not None else load_database()
    codec = FrameCodec(db, max_delta=COUNTER_MODULO - 1)  # a reader: every step is a loss
    authentic = _Authentic(key)
    rows: list[TraceRow] = []
    t0: float | None = None
    for msg in messages:
        if t0 is None:
            t0 = msg.timestamp
        channel = "" if msg.channel is None else str(msg.channel)
        row = TraceRow(msg.timestamp, msg.timestamp - t0, channel, msg.arbitration_id, None, "")
        if msg.is_error_frame:
            row.status = "ERROR_FRAME"
        elif msg.is_remote_frame:
            row.status = "REMOTE"
        else:
            msg, row.secoc = authentic.split(msg)
            dec = codec.decode(msg)
            row.name, row.status = dec.name, dec.status.value
            if dec.name is not None:
                try:
                    row.values = dict(
                        db.decode_message(msg.arbitration_id, bytes(msg.data), decode_choices=False)
                    )
                except Exception:  # wrong length etc.: keep the E2E verdict, no values
                    row.values = {}
        rows.append(row)
    return rows


@dataclass
class IdStats:
    """Statistics of one arbitration ID in a trace."""

    arbitration_id: int
    name: str | None
    count: int = 0
    cycle_mean: float = math.nan  # s
    cycle_std: float = math.nan  # s (jitter, standard deviation of the intervals)
    cycle_min: float = math.nan  # s
    cycle_max: float = math.nan  # s
    counter_gaps: int = 0  # LOST events
    lost_frames: int = 0
    repeated: int = 0
    crc_errors: int = 0
    wrong_length: int = 0
    nominal_cycle: float | None = None  # s, GenMsgCycleTime of the DBC
    secured: int = 0  # SecOC frames
    secoc_failures: int = 0  # of those, refused by the key (bad MAC, replayed, untimely)
    rejected: dict[str, int] = field(default_factory=dict)  # reason -> count, from the log
    second_sender: dict[str, int] = field(default_factory=dict)  # mark -> count

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def _stats_of(stats: dict[int, IdStats], can_id: int, codec: FrameCodec) -> IdStats:
    st = stats.get(can_id)
    if st is None:
        name = codec.name_of(can_id)
        st = stats[can_id] = IdStats(can_id, name)
        st.nominal_cycle = codec.layouts[name].cycle_time if name else None
    return st


def second_senders(messages: Sequence[can.Message],
                   db: cantools.database.can.Database | None = None) -> dict[int, dict[str, int]]:
    """The marks of a second sender in a trace, per ID and kind, judged with the nodes' own
    E2E rules (a frame used moves its sequence on). A frame received (``R``) on an ID the
    trace also sent (``T``: the recording node's own) is ``own_id``; a trace without
    directions (``candump -L`` of the wire) is judged as one receiver of every ID. The tick
    of the per-tick messages is the median interval of the first of them in the trace."""
    codec = FrameCodec(db if db is not None else load_database())
    plain = [m for m in messages if not (m.is_error_frame or m.is_remote_frame
                                         or m.is_extended_id)
             and codec.name_of(m.arbitration_id) is not None]
    own = {m.arbitration_id for m in plain if not m.is_rx}
    names = {codec.name_of(m.arbitration_id) for m in plain}
    watch = SenderWatch.for_codec(codec, names, _tick_of(plain, codec))
    authentic = _Authentic(None)
    for m in plain:
        name = codec.name_of(m.arbitration_id)
        if m.arbitration_id in own:
            if m.is_rx:
                watch.other(name, m.timestamp, Mark.OWN_ID)
            continue
        frame = authentic.split(m)[0]
        dec = codec.decode(frame, commit=False)
        watch.frame(name, m.timestamp, dec.status, dec.counter, bytes(frame.data))
        codec.accept(dec)
    return {codec.frame_id(name): {k: v["count"] for k, v in entry["marks"].items()}
            for name, entry in watch.report().items() if entry["marks"]}


def _tick_of(plain: Sequence[can.Message], codec: FrameCodec) -> float:
    """The median interval of the per-tick message heard most (DBC's shortest cycle) [s]."""
    cycles = {n: layout.cycle_time for n, layout in codec.layouts.items() if layout.cycle_time}
    shortest = min(cycles.values(), default=0.001)
    times: dict[int, list[float]] = {}
    for m in plain:
        if cycles.get(codec.name_of(m.arbitration_id) or "") == shortest:
            times.setdefault(m.arbitration_id, []).append(m.timestamp)
    series = max(times.values(), key=len, default=[])
    gaps = [b - a for a, b in zip(series[:-1], series[1:], strict=True) if b > a]
    return statistics.median(gaps) if gaps else shortest


def trace_stats(
    messages: Iterable[can.Message], db: cantools.database.can.Database | None = None,
    key: bytes | None = None, rejects: Iterable[tuple[int, str]] = (),
) -> dict[int, IdStats]:
    """Per-ID count, cycle time (mean, std, min, max), counter gaps, repeats, CRC and length
    errors, SecOC frames (verified with ``key`` when given), and the refusals of ``rejects``
    (``(ID, reason)``, see :func:`read_rejects`)."""
    db = db if db is not None else load_database()
    codec = FrameCodec(db, max_delta=COUNTER_MODULO - 1)  # a reader: every step is a loss
    authentic = _Authentic(key)
    stats: dict[int, IdStats] = {}
    times: dict[int, list[float]] = {}
    for msg in messages:
        if msg.is_error_frame or msg.is_remote_frame:
            continue
        st = _stats_of(stats, msg.arbitration_id, codec)
        msg, verdict = authentic.split(msg)
        st.secured += verdict is not None
        st.secoc_failures += verdict not in (None, "unverified", "authentic")
        dec = codec.decode(msg)
        st.count += 1
        times.setdefault(msg.arbitration_id, []).append(msg.timestamp)
        if dec.status is E2EStatus.LOST:
            st.counter_gaps += 1
            st.lost_frames += dec.lost
        elif dec.status is E2EStatus.REPEATED:
            st.repeated += 1
        elif dec.status is E2EStatus.WRONG_CRC:
            st.crc_errors += 1
        elif dec.status is E2EStatus.WRONG_LENGTH:
            st.wrong_length += 1
    for can_id, reason in rejects:
        st = _stats_of(stats, can_id, codec)
        st.rejected[reason] = st.rejected.get(reason, 0) + 1
    for can_id, marks in second_senders(messages, db).items():
        _stats_of(stats, can_id, codec).second_sender = marks
    for can_id, ts in times.items():
        dts = [b - a for a, b in zip(ts[:-1], ts[1:], strict=True)]
        if dts:
            st = stats[can_id]
            mean = sum(dts) / len(dts)
            st.cycle_mean = mean
            st.cycle_std = math.sqrt(sum((d - mean) ** 2 for d in dts) / len(dts))
            st.cycle_min, st.cycle_max = min(dts), max(dts)
    return dict(sorted(stats.items()))


def resolve_signal(db: cantools.database.can.Database, spec: str) -> tuple[str, str]:
    """``"Message.signal"`` or a bare signal name unique in the DBC -> (message, signal)."""
    if "." in spec:
        mname, sname = spec.split(".", 1)
        try:
            msg = db.get_message_by_name(mname)
        except KeyError:
            raise TraceError(f"no message {mname!r} in the DBC") from None
        if sname not in {s.name for s in msg.signals}:
            raise TraceError(f"no signal {sname!r} in message {mname}")
        return mname, sname
    owners = [m.name for m in db.messages if spec in {s.name for s in m.signals}]
    if not owners:
        raise TraceError(f"no signal {spec!r} in the DBC")
    if len(owners) > 1:
        raise TraceError(f"signal {spec!r} is in {', '.join(owners)}: write Message.{spec}")
    return owners[0], spec


def write_csv(rows: Sequence[TraceRow], path: str | Path) -> None:
    """Wide CSV: timestamp, t, channel, id, name, e2e, then one ``Message.signal`` column per
    signal seen (empty where a row belongs to another message)."""
    columns: list[str] = []
    seen: set[str] = set()
    for row in rows:
        for key in row.values:
            col = f"{row.name}.{key}"
            if col not in seen:
                seen.add(col)
                columns.append(col)
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["timestamp", "t", "channel", "id", "name", "e2e", *columns])
        for row in rows:
            cells = {f"{row.name}.{k}": v for k, v in row.values.items()}
            writer.writerow(
                [
                    f"{row.timestamp:.6f}",
                    f"{row.t:.6f}",
                    row.channel,
                    f"{row.arbitration_id:03X}",
                    row.name or "",
                    row.status,
                    *(cells.get(c, "") for c in columns),
                ]
            )


def plot_signals(
    rows: Sequence[TraceRow],
    signals: Sequence[str],
    out: str | Path,
    db: cantools.database.can.Database | None = None,
) -> Path:
    """One subplot per signal over time since the first frame; frames that fail E2E are
    marked with red crosses. Writes ``out`` (any matplotlib format) and returns its path."""
    import matplotlib  # lazy: slow to import, and only figures need it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    db = db if db is not None else load_database()
    specs = [resolve_signal(db, s) for s in signals]
    fig, axes = plt.subplots(len(specs), 1, sharex=True, figsize=(9, 2.2 * len(specs) + 0.6))
    axes = [axes] if len(specs) == 1 else list(axes)
    for ax, (mname, sname) in zip(axes, specs, strict=True):
        t_ok, v_ok, t_bad, v_bad = [], [], [], []
        for row in rows:
            if row.name == mname and sname in row.values:
                good = row.status in (E2EStatus.OK.value, E2EStatus.LOST.value)
                (t_ok if good else t_bad).append(row.t)
                (v_ok if good else v_bad).append(row.values[sname])
        if not t_ok and not t_bad:
            raise TraceError(f"no {mname} frames in the trace for {mname}.{sname}")
        unit = db.get_message_by_name(mname).get_signal_by_name(sname).unit or "-"
        ax.plot(t_ok, v_ok, lw=0.8, label=f"{mname}.{sname}")
        if t_bad:
            ax.plot(t_bad, v_bad, "rx", ms=4, label="E2E error")
        ax.set_ylabel(f"{sname} [{unit}]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time since first frame [s]")
    fig.tight_layout()
    out = Path(out)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def iter_table(rows: Iterable[TraceRow]) -> Iterator[str]:
    """Text table lines of decoded frames."""
    yield f"{'t [s]':>11}  {'ID':>3}  {'message':<15} {'E2E':<10} values"
    for row in rows:
        vals = " ".join(
            f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}" for k, v in row.values.items()
        )
        name = row.name or "?"
        yield f"{row.t:11.6f}  {row.arbitration_id:03X}  {name:<15} {row.status:<10} {vals}"
