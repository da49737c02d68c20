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
                 "note": "rows of len(names) float64 values in channels.f64"}, indent=1))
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
        path = self.folder / CHANNELS_MDF_NAME
        if self.csv:
            self.write_csv(self.folder / CSV_NAME)
        try:
            write_channels(path, self.names, self.units, self.data[: self.rows],
                           CHANNEL_COMMENTS, self.metadata, self.t0_wall_s)
        except (OSError, ValueError) as exc:
            raise RecordError(f"cannot write {path} ({exc}); the channels stay in "
                              f"{self.folder / RAW_NAME} (hil.record.channels.load_channels)"
                              ) from exc
        for name in (RAW_NAME, META_NAME):
            (self.folder / name).unlink(missing_ok=True)
        return path

    def write_csv(self, path: Path) -> None:
        """Write the rows recorded so far as CSV, units in the header."""
        header = ",".join(f"{n} [{u}]" for n, u in zip(self.names, self.units, strict=True))
        np.savetxt(path, self.data[: self.rows], delimiter=",", header=header, comments="",
                   fmt="%.9g")


def has_channels(folder: Path) -> bool:
    """True when ``folder`` holds recorded channels (the MDF4, or a killed run's raw pair)."""
    folder = Path(folder)
    return ((folder / CHANNELS_MDF_NAME).is_file()
            or ((folder / META_NAME).is_file() and (folder / RAW_NAME).is_file()))


def load_channels(folder: Path) -> dict[str, np.ndarray]:
    """Read the channels of a run folder: ``channels.mf4`` when the run closed it, else the
    raw ``channels.f64`` a killed run leaves."""
    folder = Path(folder)
    if (folder / CHANNELS_MDF_NAME).exists():
        return read_channels(folder / CHANNELS_MDF_NAME)
    try:
        meta = json.loads((folder / META_NAME).read_text())
        raw = np.fromfile(folder / RAW_NAME, dtype="<f8")
    except (OSError, ValueError) as exc:
        raise RecordError(f"{folder} holds no readable channels ({exc})") from exc
    names = meta["names"]
    raw = raw[: raw.size - raw.size % len(names)].reshape(-1, len(names))
    return {n: raw[:, i] for i, n in enumerate(names)}
