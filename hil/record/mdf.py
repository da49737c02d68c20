"""ASAM MDF4 files of a run (MDF 4.10, written and read with asammdf; CANape, MATLAB's
Vehicle Network Toolbox and asammdf's own GUI open them).

- ``channels.mf4``: one channel group with the master channel ``t`` [s] and every recorded
  channel as float64 with its unit and a comment saying what it is; the file header carries
  the run's metadata (road, controller, damper, rate, ...) as MDF ``common_properties``.

Both files' header ``start_time`` is the wall time of the run's t = 0 (in real time the
deadline of tick 0), and both master channels are the run's time t [s] (the trace's frames
of the standstill before t = 0 have negative times), so asammdf shows both on one axis.
- ``trace.mf4``: the CAN trace as ASAM MDF bus logging, one ``CAN_DataFrame`` channel group
  (``ID``, ``IDE``, ``DLC``, ``DataLength``, ``DataBytes``, ``Dir``, ``BusChannel``, and for
  CAN FD ``EDL`` and ``BRS``) with the DBC attached, so that asammdf's
  ``extract_bus_logging`` and python-can's ``MF4Reader`` read it back.

Both are written once, at the end of a run, with transposed deflate compression; while the
run goes, the raw channel file and the candump log are what a crash leaves (see
:mod:`hil.record.channels`, :mod:`hil.record.trace`).
"""

from __future__ import annotations

import datetime as _dt
import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from asammdf import MDF, Signal, Source

CHANNELS_MDF_NAME, TRACE_MDF_NAME = "channels.mf4", "trace.mf4"
_VERSION = "4.10"
_COMPRESSION = 2  # transposed deflate: the smallest files asammdf writes

#: Data bytes a CAN FD frame carries at most (a classic frame uses the first 8).
CAN_FD_MAX_DATA = 64
#: One CAN or CAN FD data frame as ASAM MDF bus logging stores it (a structure channel):
#: ``EDL`` 1 for a CAN FD frame, ``BRS`` its bit rate switch, as python-can's MF4 writer has it.
CAN_FRAME_DTYPE = np.dtype([
    ("CAN_DataFrame.BusChannel", "<u1"), ("CAN_DataFrame.ID", "<u4"),
    ("CAN_DataFrame.IDE", "<u1"), ("CAN_DataFrame.DLC", "<u1"),
    ("CAN_DataFrame.DataLength", "<u1"),
    ("CAN_DataFrame.DataBytes", f"({CAN_FD_MAX_DATA},)u1"),
    ("CAN_DataFrame.Dir", "<u1"), ("CAN_DataFrame.EDL", "<u1"), ("CAN_DataFrame.BRS", "<u1")])


def header_comment(description: str, properties: Mapping[str, object]) -> str:
    """An MDF4 ``HDcomment`` XML: ``description`` and ``properties`` as common_properties."""
    root = ET.Element("HDcomment")
    ET.SubElement(root, "TX").text = description
    common = ET.SubElement(root, "common_properties")
    for name, value in properties.items():
        ET.SubElement(common, "e", name=str(name)).text = "" if value is None else str(value)
    return ET.tostring(root, encoding="unicode")


def header_properties(mdf: MDF) -> dict[str, str]:
    """The common_properties of a file's header comment, by name."""
    root = ET.fromstring(mdf.header.comment)
    return {e.get("name", ""): e.text or "" for e in root.iter("e")}


def _start_time(epoch_s: float) -> _dt.datetime:
    """A header's start time: ``epoch_s`` [s since the epoch] as an aware UTC datetime."""
    return _dt.datetime.fromtimestamp(epoch_s, tz=_dt.UTC)


def write_channels(path: Path, names: Sequence[str], units: Sequence[str], data: np.ndarray,
                   comments: Mapping[str, str], metadata: Mapping[str, object],
                   t0_wall_s: float) -> Path:
    """Write ``data`` (rows of ``names``, the first of which is the time ``t`` [s]) to an
    MDF4 file at ``path``, its start time the wall time of t = 0 ``t0_wall_s`` [s since the
    epoch]; return the path."""
    mdf = MDF(version=_VERSION)
    try:
        mdf.header.start_time = _start_time(t0_wall_s)
        mdf.header.comment = header_comment("suspension-hil run: recorded channels",
                                            metadata)
        t = np.ascontiguousarray(data[:, 0])
        signals = [Signal(np.ascontiguousarray(data[:, i]), t, name=name, unit=unit,
                          comment=comments.get(name, ""))
                   for i, (name, unit) in enumerate(zip(names, units, strict=True)) if i]
        mdf.append(signals, acq_name="suspension-hil bench",
                   comment="one row per tick; master channel t [s]")
        _save(mdf, Path(path))
    finally:
        mdf.close()
    return Path(path)


def _save(mdf: MDF, path: Path) -> None:
    """Save under a temporary name, then rename: a reader never finds half a file."""
    part = path.with_name(path.stem + ".part.mf4")
    mdf.save(part, overwrite=True, compression=_COMPRESSION)
    os.replace(part, path)


def read_channels(path: Path) -> dict[str, np.ndarray]:
    """The channels of an MDF4 file written by :func:`write_channels` (``t`` first)."""
    mdf = MDF(path)
    try:
        out: dict[str, np.ndarray] = {}
        for group_index, group in enumerate(mdf.groups):
            for channel_index, channel in enumerate(group.channels):
                if channel_index == 0:
                    continue  # the master; taken from the first signal's timestamps
                sig = mdf.get(channel.name, group_index, channel_index)
                out.setdefault("t", np.asarray(sig.timestamps, dtype=float))
                out[channel.name] = np.asarray(sig.samples, dtype=float)
        return out
    finally:
        mdf.close()


def write_can_frames(path: Path, frames: np.ndarray, timestamps: np.ndarray,
                     database: Path | None, channel_name: str,
                     t0_wall_s: float | None = None) -> Path:
    """Write CAN frames (records of :data:`CAN_FRAME_DTYPE`) received or sent at
    ``timestamps`` [s since the epoch] as MDF4 bus logging, with ``database`` attached; the
    start time is ``t0_wall_s`` (the run's t = 0; None: the first frame's time) and the
    master channel the time since it [s]."""
    mdf = MDF(version=_VERSION)
    try:
        start = (float(t0_wall_s) if t0_wall_s is not None
                 else float(timestamps[0]) if timestamps.size else 0.0)
        mdf.header.start_time = _start_time(start)
        mdf.header.comment = header_comment("suspension-hil run: CAN trace",
                                            {"bus": channel_name, "frames": frames.size})
        source = Source(name=channel_name, path=channel_name, comment="CAN bus of the bench",
                        source_type=Source.SOURCE_BUS, bus_type=Source.BUS_TYPE_CAN)
        attachment = None
        if database is not None:
            attachment = (Path(database).read_bytes(), Path(database).name, None)
        mdf.append(Signal(frames, np.asarray(timestamps, float) - start, name="CAN_DataFrame",
                          source=source, attachment=attachment))
        _save(mdf, Path(path))
    finally:
        mdf.close()
    return Path(path)
