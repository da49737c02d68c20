"""Road profiles for the bench: height zr(t) [m] under the wheel at time t [s].

Every road offers one interface (:class:`Road`): ``height(t)`` and ``velocity(t)`` for a float or
an array of times, plus ``name``, ``default_duration`` [s] and ``describe()`` (a JSON-ready dict
for ``summary.json``). ``height(float)`` is called every tick of a 1-10 kHz loop, so its cost is
O(1) with no array work: analytic roads evaluate a closed form with :mod:`math`; random and file
roads are precomputed on a uniform grid and interpolated linearly by index arithmetic.

Roads (the registry :data:`ROADS`, built by :func:`make_road`):

- ``bump``: GB/T 5902 long slope bump (paper eq. 3.10, read as a cosine bump, see docs/roads.md)
  ``q = h/2 (1 - cos(2 pi x / L))`` for ``0 < x < L``, else 0, ``x = v (t - t_start)``.
- ``iso8608``: paper eq. 3.11, first-order filtered white noise
  ``zr' = -2 pi n00 v zr + 2 pi n0 sqrt(Gq(n0) v) w``, ISO 8608 classes A..H, exact
  discretisation on a fine time grid; the noise intensity is chosen so that the displacement
  PSD equals ISO 8608's one-sided ``Gq(n) = Gq(n0) (n/n0)^-2`` (``noise="iso"``), or the
  paper's literal unit-intensity two-sided noise, which doubles the PSD (``noise="literal"``).
- ``sine``: ``A sin(2 pi f t)``; ``sweep``: log or linear chirp ``f_start..f_end`` over the
  duration; ``csv``: a file of time [s] or distance [m] vs height [m].

Errors are :class:`RoadError` (a :class:`hil.errors.ConfigError`).
"""

from __future__ import annotations

import pathlib
from collections.abc import Callable

from hil.road.analytic import BumpRoad, SineRoad, SweepRoad
from hil.road.base import Road, RoadError, check_positive
from hil.road.csv_file import CsvRoad
from hil.road.iso8608 import GQ_N0, N0, N00, IsoRoad, iso_psd, spatial_psd

__all__ = [
    "GQ_N0",
    "N0",
    "N00",
    "ROADS",
    "ROAD_ALIASES",
    "ROAD_NAMES",
    "ROAD_OPTIONS",
    "BumpRoad",
    "CsvRoad",
    "IsoRoad",
    "Road",
    "RoadError",
    "SineRoad",
    "SweepRoad",
    "iso_psd",
    "make_road",
    "spatial_psd",
]


def _bump(o: dict) -> Road:
    return BumpRoad(o["height"], o["length"], o["speed"], o["t_start"], o["duration"] or 5.0)


def _iso(o: dict) -> Road:
    return IsoRoad(o["road_class"], o["speed"], o["duration"] or 60.0, o["seed"], o["noise"],
                   o["dt"])


def _sine(o: dict) -> Road:
    amplitude = 0.01 if o["amplitude"] is None else o["amplitude"]
    return SineRoad(amplitude, o["freq"], o["duration"] or 10.0)


def _sweep(o: dict) -> Road:
    amplitude = 0.005 if o["amplitude"] is None else o["amplitude"]
    return SweepRoad(amplitude, o["f_start"], o["f_end"], o["duration"] or 60.0,
                     o["sweep_mode"])


def _csv(o: dict) -> Road:
    if o["csv_path"] is None:
        raise RoadError("road 'csv' needs a file: give csv_path (--road-file PATH)")
    return CsvRoad(o["csv_path"], o["speed"], o["duration"], o["dt"])


#: Road name -> builder from the options of :func:`make_road` (``iso`` is an alias).
ROADS: dict[str, Callable[[dict], Road]] = {
    "bump": _bump, "iso8608": _iso, "sine": _sine, "sweep": _sweep, "csv": _csv}
ROAD_NAMES: tuple[str, ...] = tuple(ROADS)
#: Other names of a road (``--road iso``).
ROAD_ALIASES = {"iso": "iso8608"}
#: The options of :func:`make_road` each road reads besides its duration and seed (which
#: every road takes, iso8608 draws from); an option of another road given for it is refused
#: (:class:`hil.config.RoadOptions`).
ROAD_OPTIONS: dict[str, tuple[str, ...]] = {
    "bump": ("height", "length", "t_start", "speed"),
    "iso8608": ("road_class", "noise", "speed", "dt"),
    "sine": ("freq", "amplitude"),
    "sweep": ("amplitude", "f_start", "f_end", "sweep_mode"),
    "csv": ("csv_path", "speed", "dt")}


def make_road(
    name: str,
    *,
    speed: float = 10.0,
    duration: float | None = None,
    seed: int = 0,
    road_class: str = "C",
    height: float = 0.10,
    length: float = 5.0,
    t_start: float = 0.0,
    freq: float = 1.5,
    amplitude: float | None = None,
    f_start: float = 0.5,
    f_end: float = 20.0,
    sweep_mode: str = "log",
    csv_path: str | pathlib.Path | None = None,
    noise: str = "iso",
    dt: float = 1e-4,
) -> Road:
    """Build a road by name (one of :data:`ROAD_NAMES`).

    Args:
        name: road name. speed: vehicle speed [m/s] (bump, iso8608, csv distance).
        duration: run duration [s]; None uses the road's default (bump 5, iso8608 60, sine 10,
            sweep 60, csv: the file's last time).
        seed: random seed (iso8608). road_class: ISO 8608 class A..H. noise: "iso"|"literal".
        height, length, t_start: bump height [m], length [m] and start time [s].
        freq: sine frequency [Hz]. amplitude: sine/sweep amplitude [m] (None: sine 0.01,
            sweep 0.005). f_start, f_end, sweep_mode: sweep from f_start to f_end [Hz],
            "log" or "linear". csv_path: CSV file (csv). dt: grid step [s] (iso8608, csv).
    """
    key = str(name).strip().lower()
    key = ROAD_ALIASES.get(key, key)
    if duration is not None:
        check_positive("duration", duration)
    builder = ROADS.get(key)
    if builder is None:
        raise RoadError(f"unknown road {name!r}; valid roads: {', '.join(ROAD_NAMES)}")
    options = dict(locals())
    return builder(options)
