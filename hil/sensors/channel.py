"""One sensor at run time: the plant's true value in, the converter's reading out, once per
tick of ``h`` seconds.

The chain follows the signal on a car: the sensing element adds its bias (constant, drifting,
random walk) and white noise; the anti-alias filter (second-order Butterworth, bilinear with
the -3 dB point kept, state started at rest on the first value) shapes both; the converter
samples at an instant off by the jitter (first order: the filtered slope times the offset),
saturates at its range and rounds to its step; a failed sensor repeats its last reading or
reads zero.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque

import numpy as np

from hil.sensors.spec import ChannelSpec

_BLOCK = 4096  # normal deviates drawn at once


class _Normals:
    """Standard normal deviates from one generator, drawn in blocks (cheap per tick)."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng
        self.block = rng.standard_normal(_BLOCK)
        self.i = 0
        self._drawn: deque[np.ndarray] = deque()  # blocks drawn ahead, not yet begun

    def _next_block(self) -> None:
        self.block = self._drawn.popleft() if self._drawn else self.rng.standard_normal(_BLOCK)
        self.i = 0

    def next(self) -> float:
        if self.i == _BLOCK:
            self._next_block()
        x = self.block[self.i]
        self.i += 1
        return float(x)

    def ahead(self, n: int) -> np.ndarray:
        """At least the next ``n`` deviates, in order, not taken (blocks drawn for them
        are used in turn later)."""
        while _BLOCK - self.i + _BLOCK * len(self._drawn) < n:
            self._drawn.append(self.rng.standard_normal(_BLOCK))
        return np.concatenate([self.block[self.i:], *self._drawn])

    def skip(self, n: int) -> None:
        """Take ``n`` deviates (of those :meth:`ahead` gave) unread."""
        while n > _BLOCK - self.i:
            n -= _BLOCK - self.i
            self._next_block()
        self.i += n


@dataclasses.dataclass(frozen=True)
class ChannelParams:
    """What a :class:`SensorChannel` reads with (its compiled twin is built from it): the
    tick h [s], the white noise's and the random walk's deviation per reading, the
    anti-alias biquad ((b0, b1, b2), (a1, a2)), None without one, and the spec."""

    h: float
    noise_sigma: float
    walk_sigma: float
    biquad: tuple[tuple[float, float, float], tuple[float, float]] | None
    spec: ChannelSpec


@dataclasses.dataclass(frozen=True)
class ChannelState:
    """What a :class:`SensorChannel` remembers between readings (units of the signal): a
    first reading made, the random walk, the readings saturated so far, the biquad's state
    (z1, z2), the last filtered value and the last reading."""

    started: bool
    walk: float
    saturated: int
    z: tuple[float, float]
    last_filtered: float
    last_reading: float


class SensorChannel:
    """The reading of one sensor each tick (see the module docstring)."""

    def __init__(self, spec: ChannelSpec, h: float, rng: np.random.Generator):
        self.spec = spec
        self.h = h
        self.noise_sigma = spec.noise_density / math.sqrt(2.0 * h)  # one-sided density
        self.walk_sigma = spec.bias_walk * math.sqrt(h)
        self._normals = _Normals(rng)
        self._walk = 0.0
        self.saturated = 0  # readings beyond the range
        self._filter = None
        if spec.bandwidth_hz is not None:
            from scipy import signal  # lazy: ~0.7 s of start-up that a run without one saves

            b, a = signal.butter(2, spec.bandwidth_hz, fs=1.0 / h)
            self._filter = (tuple(float(x) for x in b), tuple(float(x) for x in a[1:]))
        self._z = (0.0, 0.0)
        self._started = False
        self._last_filtered = 0.0
        self._last_reading = 0.0

    def params(self) -> ChannelParams:
        """How the channel reads (see :class:`ChannelParams`)."""
        return ChannelParams(self.h, self.noise_sigma, self.walk_sigma, self._filter,
                             self.spec)

    def state(self) -> ChannelState:
        """The reading state (see :meth:`load_state`; the deviates: :meth:`deviates`)."""
        return ChannelState(self._started, self._walk, self.saturated, self._z,
                            self._last_filtered, self._last_reading)

    def load_state(self, state: ChannelState) -> None:
        """Go on from ``state`` (one :meth:`state` gave, here or in a compiled twin)."""
        self._started, self._walk, self.saturated = state.started, state.walk, state.saturated
        self._z, self._last_filtered = state.z, state.last_filtered
        self._last_reading = state.last_reading

    def deviates(self, n: int) -> np.ndarray:
        """At least the next ``n`` standard normal deviates the readings will take, in order,
        not taken (a compiled twin reads with them; :meth:`skip_deviates` takes them)."""
        return self._normals.ahead(n)

    def skip_deviates(self, n: int) -> None:
        """Take ``n`` of the :meth:`deviates` (a compiled twin read with them)."""
        self._normals.skip(n)

    def _filtered(self, x: float) -> float:
        """One sample through the biquad (transposed direct form II)."""
        if self._filter is None:
            return x
        (b0, b1, b2), (a1, a2) = self._filter
        if not self._started:  # at rest on the first value: no start-up transient
            self._z = ((b1 + b2 - a1 - a2) * x, (b2 - a2) * x)
        z1, z2 = self._z
        y = b0 * x + z1
        self._z = (b1 * x - a1 * y + z2, b2 * x - a2 * y)
        return y

    def _bias(self, t: float) -> float:
        spec = self.spec
        if self.walk_sigma:
            self._walk += self.walk_sigma * self._normals.next()
        return spec.bias + spec.bias_drift * t + self._walk

    def read(self, true_value: float, t: float) -> float:
        """The reading at ``t`` [s] of a sensor whose true input is ``true_value``."""
        spec = self.spec
        x = true_value + self._bias(t)
        if self.noise_sigma:
            x += self.noise_sigma * self._normals.next()
        y = self._filtered(x)
        slope = (y - self._last_filtered) / self.h if self._started else 0.0
        self._last_filtered = y
        self._started = True
        if spec.jitter_s:
            y += spec.jitter_s * self._normals.next() * slope
        if spec.range is not None and abs(y) > spec.range:
            y = math.copysign(spec.range, y)
            self.saturated += 1
        if spec.resolution:
            y = round(y / spec.resolution) * spec.resolution
        d = spec.dropout
        if d is not None and t >= d.at_s and (d.for_s is None or t < d.at_s + d.for_s):
            return 0.0 if d.mode == "zero" else self._last_reading
        self._last_reading = y
        return y
