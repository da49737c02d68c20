"""The recorded channels of a run, flushed as the run goes.

Channels are kept in a preallocated array; every ``flush`` appends the new rows to
``channels.f64`` (raw little-endian float64, described by ``channels.json``), which costs
microseconds in the real-time loop. ``close`` writes the one full-rate copy a run keeps,
``channels.mf4`` (ASAM MDF4 with units, comments and the run's metadata, see
:mod:`hil.record.mdf`), and then removes the raw pair; with ``csv=True`` it also writes
``channels.csv`` with units in the header. A run that is killed before ``close`` still leaves
``channels.f64`` + ``channels.json``. :func:`load_channels` reads whichever the folder has.
Without a folder the recorder keeps the rows in memory only.
"""

from __future__ import annotations

import datetime as _dt
import json
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from can_protocol.signals import SENSOR_SIGNALS
from hil.config import RunConfig
from hil.errors import RecordError
from hil.record.mdf import CHANNELS_MDF_NAME, read_channels, write_channels

RAW_NAME, META_NAME, CSV_NAME = "channels.f64", "channels.json", "channels.csv"

#: What each channel of the bench is (the MDF4 channel comments).
CHANNEL_COMMENTS: dict[str, str] = {
    "t": "simulated time at the end of the tick",
    "zr": "road height under the tyre during the tick",
    "body_acc": "vertical acceleration of the body (sprung mass)",
    "wheel_acc": "vertical acceleration of the wheel (unsprung mass)",
    "susp_defl": "suspension working space zs - zu, 0 at static equilibrium",
    "body_vel": "vertical velocity of the body",
    "wheel_vel": "vertical velocity of the wheel",
    "defl_vel": "suspension deflection velocity",
    "tire_load": "dynamic tyre load ku (zu - zr), 0 at static equilibrium",
    "damper_force": "force of the damper",
    "body_pos": "vertical position of the body",
    "wheel_pos": "vertical position of the wheel",
    "current": "MR coil current applied in the tick (ECU command held, or failsafe)",
    "c_demand": "damping coefficient of the command applied in the tick",
    "cmd_age": "age of the applied command since the bench received it",
    "failsafe": "1 while the bench applies its failsafe command, else 0",
}
CHANNEL_COMMENTS.update({f"{name}_meas": f"{name} as the car's sensor measured it (what the "
                         "Sensors frame carries; hil.sensors)" for name in SENSOR_SIGNALS})


def run_metadata(config: RunConfig, fmu: Path, road: Mapping[str, object],
                 mode: str) -> dict[str, object]:
    """What the channels file says of its run: mode, controller, plant, road, rate, faults."""
    out: dict[str, object] = {
        "mode": mode, "controller": config.controller, "damper": config.damper,
        "sensors": config.sensors, "rate_hz": config.rate_hz, "fmu": str(fmu),
        "fmi_version": config.fmi_version,
        "recorded": _dt.datetime.now().isoformat(timespec="seconds"),
    }
    out.update({f"road.{k}": v for k, v in road.items()})
    if config.faults.active:
        out["faults"] = json.dumps(vars(config.faults))
    return out


class ChannelRecorder:
    """Record one row of float channels per tick into ``folder`` (None: in memory only)."""

    def __init__(self, folder: Path | None, names: Sequence[str], units: Sequence[str],
                 capacity: int, *, metadata: Mapping[str, object] | None = None,
                 csv: bool = False):
        self.folder = None if folder is None else Path(folder)
        self.names = list(names)
        self.units = list(units)
        self.metadata = dict(metadata or {})
        self.csv = csv
        self.data = np.full((capacity, len(self.names)), np.nan)
        self.rows = 0
        #: The wall time of t = 0 [s since the epoch], the MDF4 file's start time: when the
        #: recording began; the real-time loop sets it to the deadline of tick 0.
        self.t0_wall_s = time.time()
        self._flushed = 0
        self._raw = None
        if self.folder is not None:
            (self.folder / META_NAME).write_text(json.dumps(
                {"names": self.names, "units": self.units, "dtype": "<f8",
                 "note": "rows of len(names) float64 values in channels.f64",
                 "metadata": self.metadata, "t0_wall_s": self.t0_wall_s}, indent=1,
                default=str))
            self._raw = open(self.folder / RAW_NAME, "wb")  # noqa: SIM115 - closed in close()

    def record(self, row: Sequence[float]) -> None:
        """Store one row (in the order of ``names``)."""
        self.data[self.rows] = row
        self.rows += 1

    def flush(self) -> None:
        """Append the rows recorded since the last flush to the raw file."""
        if self._raw is not None and self.rows > self._flushed:
            self.data[self._flushed:self.rows].astype("<f8").tofile(self._raw)
            self._raw.flush()
            self._flushed = self.rows

    def column(self, name: str) -> np.ndarray:
        """The recorded values of one channel so far."""
        return self.data[: self.rows, self.names.index(name)]

    def close(self) -> Path | None:
        """Flush, close the raw file, write ``channels.mf4`` (and the CSV on request), then
        remove the raw pair; return the MDF4 path (None in memory). RecordError, with the raw
        file kept, when the MDF4 cannot be written."""
        if self._raw is None:
            return None
        if not self._raw.closed:
            self.flush()
            self._raw.close()
        return _write_full_rate(self.folder, self.names, self.units, self.data[: self.rows],
                                self.metadata, self.csv, self.t0_wall_s)

    def write_csv(self, path: Path) -> None:
        """Write the rows recorded so far as CSV, units in the header."""
        _write_csv(path, self.names, self.units, self.data[: self.rows])


def _write_csv(path: Path, names: Sequence[str], units: Sequence[str], rows: np.ndarray) -> None:
    header = ",".join(f"{n} [{u}]" for n, u in zip(names, units, strict=True))
    np.savetxt(path, rows, delimiter=",", header=header, comments="", fmt="%.9g")


def _write_full_rate(folder: Path, names: Sequence[str], units: Sequence[str], rows: np.ndarray,
                     metadata: Mapping[str, object], csv: bool, t0_wall_s: float) -> Path:
    """``channels.mf4`` (its start time ``t0_wall_s`` [s since the epoch]; and
    ``channels.csv`` with ``csv``) from ``rows``, then the raw pair removed; RecordError,
    with the raw pair kept, when the MDF4 cannot be written."""
    path = folder / CHANNELS_MDF_NAME
    if csv:
        _write_csv(folder / CSV_NAME, names, units, rows)
    try:
        write_channels(path, names, units, rows, CHANNEL_COMMENTS, metadata, t0_wall_s)
    except (OSError, ValueError) as exc:
        raise RecordError(f"cannot write {path} ({exc}); the channels stay in "
                          f"{folder / RAW_NAME} (hil.record.channels.load_channels)") from exc
    for name in (RAW_NAME, META_NAME):
        (folder / name).unlink(missing_ok=True)
    return path


def has_raw_channels(folder: Path) -> bool:
    """True when ``folder`` holds the raw pair a run leaves until it closes its recorder."""
    return (Path(folder) / META_NAME).is_file() and (Path(folder) / RAW_NAME).is_file()


def close_raw_channels(folder: Path, csv: bool = False, t0_wall_s: float | None = None) -> Path:
    """Turn the raw pair a killed run left in ``folder`` into ``channels.mf4`` (and the CSV
    with ``csv``), as the recorder's ``close`` would have: every whole row written, the
    metadata ``channels.json`` kept (the file header's, once the run recorded it there), the
    start time ``t0_wall_s`` [s since the epoch] (None: when the recording began)."""
    folder = Path(folder)
    meta = _raw_meta(folder)
    rows = _raw_rows(folder, len(meta["names"]))
    t0 = t0_wall_s if t0_wall_s is not None else meta.get("t0_wall_s")
    start = ("tick 0's deadline as the bench's heartbeats in candump.log tell it"
             if t0_wall_s is not None else "when the recording began")
    metadata = {**(meta.get("metadata") or {}), "recovered": "from channels.f64 after the "
                f"run's process ended without closing it; the start time is {start}"}
    t0 = float(t0) if t0 is not None else (folder / RAW_NAME).stat().st_ctime
    return _write_full_rate(folder, meta["names"], meta["units"], rows, metadata, csv, t0)


def _raw_meta(folder: Path) -> dict:
    try:
        return json.loads((folder / META_NAME).read_text())
    except (OSError, ValueError) as exc:
        raise RecordError(f"{folder / META_NAME} is not readable ({exc})") from exc


def _raw_rows(folder: Path, n_names: int) -> np.ndarray:
    """The whole rows of ``channels.f64`` (a row cut by the kill is left out)."""
    try:
        raw = np.fromfile(folder / RAW_NAME, dtype="<f8")
    except (OSError, ValueError) as exc:
        raise RecordError(f"{folder / RAW_NAME} is not readable ({exc})") from exc
    return raw[: raw.size - raw.size % n_names].reshape(-1, n_names)


def has_channels(folder: Path) -> bool:
    """True when ``folder`` holds recorded channels (the MDF4, or a killed run's raw pair)."""
    folder = Path(folder)
    return (folder / CHANNELS_MDF_NAME).is_file() or has_raw_channels(folder)


def load_channels(folder: Path) -> dict[str, np.ndarray]:
    """Read the channels of a run folder: ``channels.mf4`` when the run closed it, else the
    raw ``channels.f64`` a killed run leaves."""
    folder = Path(folder)
    if (folder / CHANNELS_MDF_NAME).exists():
        return read_channels(folder / CHANNELS_MDF_NAME)
    try:
        names = _raw_meta(folder)["names"]
        raw = _raw_rows(folder, len(names))
    except RecordError as exc:
        raise RecordError(f"{folder} holds no readable channels ({exc})") from exc
    return {n: raw[:, i] for i, n in enumerate(names)}
