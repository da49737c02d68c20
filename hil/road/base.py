"""The road interface (:class:`Road`) and the sampled-road base every file or random road uses.

``height(float)`` is called every tick of a 1-10 kHz loop, so its cost is O(1) with no array
work: analytic roads evaluate a closed form with :mod:`math`; random and file roads are
precomputed on a uniform grid and interpolated linearly by index arithmetic.
"""

from __future__ import annotations

import array
import math
from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from hil.errors import ConfigError

_MAX_GRID = 8_000_000  # samples (64 MB per array); longer roads get a coarser grid


def grid_step(dt: float, span: float) -> float:
    """dt, or for a span that would need more than _MAX_GRID samples the next 1-2-5 step."""
    if span / dt < _MAX_GRID - 1:
        return dt
    need = span / (_MAX_GRID - 2)
    decade = 10.0 ** math.floor(math.log10(need))
    return next(m * decade for m in (1.0, 2.0, 5.0, 10.0) if m * decade >= need)


class RoadError(ConfigError):
    """A bad road name, parameter or road file."""


Times = float | np.ndarray


class Road(ABC):
    """A road height zr(t) [m] seen by the wheel at time t [s] (t < 0 gives the t = 0 side)."""

    name: str = ""
    default_duration: float = 0.0
    #: A random road: a run on it is judged by its spectra (PSDs), not by a time history.
    random_road: bool = False

    @abstractmethod
    def height(self, t: Times) -> Times:
        """Road height [m] at time(s) t [s]; a float for a float, an array for an array."""

    @abstractmethod
    def velocity(self, t: Times) -> Times:
        """Road vertical velocity dzr/dt [m/s] at time(s) t [s]."""

    @abstractmethod
    def describe(self) -> dict[str, Any]:
        """Parameters and reading of this road, JSON-serialisable (for summary.json)."""


class _GridRoad(Road):
    """A road sampled on a uniform time grid t_k = k dt, k = 0..N-1, linear in between.

    Outside [0, (N-1) dt] the end values are held (velocity 0).
    """

    def _set_grid(self, z: np.ndarray, dt: float) -> None:
        z = np.ascontiguousarray(z, dtype=float)
        if z.size < 2:
            raise RoadError("a sampled road needs at least two samples")
        self._dt = float(dt)
        self._inv_dt = 1.0 / self._dt
        self._n = int(z.size)
        # array.array indexing returns plain floats (cheaper than numpy scalars) and the numpy
        # view shares its memory, so the scalar and the vector paths read the same samples.
        self._zbuf = array.array("d", z.tobytes())
        self._z = np.frombuffer(self._zbuf, dtype=float)
        slope = np.diff(self._z) * self._inv_dt
        self._sbuf = array.array("d", slope.tobytes())
        self._s = np.frombuffer(self._sbuf, dtype=float)
        self._kmax = self._n - 2  # last segment index
        self._t_end = (self._n - 1) * self._dt

    @property
    def grid_step(self) -> float:
        """Grid step [s] of the precomputed samples."""
        return self._dt

    @property
    def samples(self) -> np.ndarray:
        """Read-only view of the grid samples [m] at t_k = k * grid_step."""
        v = self._z.view()
        v.flags.writeable = False
        return v

    def height(self, t: Times) -> Times:
        if isinstance(t, (float, int)):
            u = t * self._inv_dt
            if u <= 0.0:
                return self._zbuf[0]
            k = int(u)
            if k > self._kmax:
                return self._zbuf[self._n - 1]
            return self._zbuf[k] + (u - k) * self._dt * self._sbuf[k]
        tt = np.asarray(t, dtype=float)
        u = np.clip(tt * self._inv_dt, 0.0, self._n - 1)
        k = np.minimum(u.astype(np.intp), self._kmax)
        out = self._z[k] + (u - k) * self._dt * self._s[k]
        return float(out) if out.ndim == 0 else out

    def velocity(self, t: Times) -> Times:
        if isinstance(t, (float, int)):
            if t < 0.0 or t >= self._t_end:
                return 0.0
            return self._sbuf[int(t * self._inv_dt)]
        tt = np.asarray(t, dtype=float)
        k = np.clip((tt * self._inv_dt).astype(np.intp), 0, self._kmax)
        out = np.where((tt < 0.0) | (tt >= self._t_end), 0.0, self._s[k])
        return float(out) if out.ndim == 0 else out


def check_finite(what: str, v: float) -> None:
    if not isinstance(v, (int, float)) or not math.isfinite(v):
        raise RoadError(f"road parameter {what} = {v!r} must be a finite number")


def check_positive(what: str, v: float) -> None:
    check_finite(what, v)
    if v <= 0:
        raise RoadError(f"road parameter {what} = {v!r} must be positive")
