"""A road read from a CSV file of time or distance against height, in the units its header
names (``t [ms]``, ``z [mm]``; SI without one)."""

from __future__ import annotations

import csv
import math
import pathlib
from typing import Any

import numpy as np

from hil.errors import ConfigError
from hil.road.base import RoadError, _GridRoad, check_positive, grid_step
from hil.units import factor, parse_unit

_TIME_NAMES = ("t", "time")
_DIST_NAMES = ("x", "distance")
_HEIGHT_NAMES = ("z", "height", "zr")
#: The SI unit of each kind of column (a header's unit is converted to it).
_SI = {"time": "s", "distance": "m", "height": "m"}


def _colname(raw: str) -> str:
    """'Time [s]' -> 'time', 'zr (m)' -> 'zr'."""
    name = raw.strip().lower()
    for sep in ("[", "("):
        name = name.split(sep, 1)[0]
    return name.strip()


def _colunit(raw: str) -> str | None:
    """'Time [ms]' -> 'ms', 'zr (mm)' -> 'mm', 'z' -> None (the column is in SI)."""
    text = raw.strip()
    for open_, close in (("[", "]"), ("(", ")")):
        if open_ in text:
            inner = text.split(open_, 1)[1]
            return inner[:inner.rfind(close)].strip() if close in inner else inner.strip()
    return None


def _column_factor(path: pathlib.Path, line: int, raw: str, kind: str) -> tuple[float, str]:
    """The factor from the unit of header cell ``raw`` to SI, and that unit's name."""
    unit = _colunit(raw)
    if unit is None:
        return 1.0, _SI[kind]
    try:
        return factor(parse_unit(unit), _SI[kind], what=raw.strip()), unit
    except ConfigError as exc:
        raise RoadError(f"road file {path}: line {line}: {exc}") from None


class CsvRoad(_GridRoad):
    """A road from a CSV file: a header row naming a time column (``t``/``time``) or a
    distance column (``x``/``distance``, converted to time with ``speed``) and a height
    column (``z``/``height``/``zr``); a unit in brackets after the name is converted
    (``t [ms]``, ``z [mm]``, ``x (km)``; :mod:`hil.units`), without one a column is in SI
    (s, m); lines starting with ``#`` are skipped. Times (or distances) must increase
    strictly. The file is resampled once onto a uniform grid of step ``dt`` [s] (linear
    interpolation); before the first and after the last row the end heights are held.
    """

    name = "csv"

    def __init__(
        self,
        path: str | pathlib.Path,
        speed: float = 10.0,
        duration: float | None = None,
        dt: float = 1e-4,
    ) -> None:
        check_positive("speed", speed)
        check_positive("dt", dt)
        self.path = pathlib.Path(path)
        self.speed = float(speed)
        t, z, self.column_kind, self.rows, self.units = _read_road_csv(self.path, self.speed)
        self.t_first, self.t_last = float(t[0]), float(t[-1])
        self.default_duration = float(duration) if duration is not None else self.t_last
        if self.default_duration <= 0.0:
            raise RoadError(
                f"road file {self.path}: the last row is at t = {self.t_last:g} s; the file must "
                "reach beyond t = 0 (or give --duration)"
            )
        span = max(self.t_last, self.default_duration)
        dt = grid_step(float(dt), span)
        n = int(math.ceil(span / dt)) + 1
        grid = np.arange(n) * dt
        self._set_grid(np.interp(grid, t, z), dt)

    def describe(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "file": str(self.path),
            "column": self.column_kind,
            "rows": self.rows,
            "units": self.units,
            "speed_mps": self.speed,
            "t_first_s": self.t_first,
            "t_last_s": self.t_last,
            "grid_step_s": self._dt,
            "default_duration_s": self.default_duration,
        }


def _read_road_csv(path: pathlib.Path, speed: float
                   ) -> tuple[np.ndarray, np.ndarray, str, int, dict[str, str]]:
    """Parse and validate a road CSV; returns (t [s], z [m], 'time'|'distance', rows, the
    unit of each column as the header gives it)."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise RoadError(f"road file {path}: cannot read it ({exc.strerror or exc})") from None
    lines = [(i + 1, ln) for i, ln in enumerate(text.splitlines())
             if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise RoadError(f"road file {path}: empty; give a header 't,z' (or 'x,z') and rows")
    rows = list(csv.reader([ln for _, ln in lines]))
    header = [_colname(h) for h in rows[0]]
    hline = lines[0][0]

    def find(names: tuple[str, ...]) -> int | None:
        hits = [i for i, h in enumerate(header) if h in names]
        if len(hits) > 1:
            raise RoadError(f"road file {path}: line {hline}: more than one column of "
                            f"{'/'.join(names)}; keep one")
        return hits[0] if hits else None

    it, ix, iz = find(_TIME_NAMES), find(_DIST_NAMES), find(_HEIGHT_NAMES)
    wanted = "a header with 't' or 'time' [s] (or 'x'/'distance' [m]) and 'z'/'height'/'zr' [m]"
    if iz is None or (it is None and ix is None):
        raise RoadError(f"road file {path}: line {hline}: header {rows[0]} lacks columns; "
                        f"need {wanted}")
    if it is not None and ix is not None:
        raise RoadError(f"road file {path}: line {hline}: both a time and a distance column; "
                        "keep one of them")
    ia, kind = (it, "time") if it is not None else (ix, "distance")
    ka, unit_a = _column_factor(path, hline, rows[0][ia], kind)
    kz, unit_z = _column_factor(path, hline, rows[0][iz], "height")
    data = rows[1:]
    if len(data) < 2:
        raise RoadError(f"road file {path}: needs at least two data rows below the header")
    a = np.empty(len(data))
    z = np.empty(len(data))
    for j, (row, (lineno, _)) in enumerate(zip(data, lines[1:], strict=True)):
        for col, dest, what in ((ia, a, kind), (iz, z, "height")):
            try:
                v = float(row[col])
            except (IndexError, ValueError):
                cell = row[col] if col < len(row) else "<missing>"
                raise RoadError(f"road file {path}: line {lineno}: {what} {cell!r} is not a "
                                "number; fix or delete the row") from None
            if not math.isfinite(v):
                raise RoadError(f"road file {path}: line {lineno}: {what} is {v}; give a finite "
                                "number or delete the row")
            dest[j] = v
        if j and a[j] <= a[j - 1]:
            unit = unit_a
            raise RoadError(f"road file {path}: line {lineno}: {kind} {a[j]:g} {unit} does not "
                            f"increase (previous {a[j - 1]:g} {unit}); sort the rows by {kind} "
                            "and remove duplicates")
    a, z = a * ka, z * kz
    t = a if kind == "time" else a / speed
    return t, z, kind, len(data), {kind: unit_a, "height": unit_z}
