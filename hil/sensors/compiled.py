"""The sensors compiled (``hil/sensors/c/sensor_channel.c``): the state of a
:class:`SensorChannel` copied into the C struct and back, and the normal deviates it will
draw, drawn beforehand from its own generator in the same blocks, so that the compiled
readings are the Python ones bit for bit."""

from __future__ import annotations

import ctypes
import math
from pathlib import Path

import numpy as np

from hil.sensors.channel import _BLOCK, SensorChannel

__all__ = ["C_DIR", "SOURCES", "CompiledSensor", "SensorStruct"]

C_DIR = Path(__file__).resolve().parent / "c"
SOURCES = (C_DIR / "sensor_channel.c",)
_d, _i32, _i64 = ctypes.c_double, ctypes.c_int32, ctypes.c_int64


class SensorStruct(ctypes.Structure):
    """``hil_sensor``."""
    _fields_ = [*((n, _i32) for n in ("active", "has_filter", "has_range", "has_resolution",
                                      "has_dropout", "dropout_zero", "has_drop_end",
                                      "started")),
                *((n, _d) for n in ("h", "noise_sigma", "walk_sigma", "bias", "bias_drift",
                                    "jitter_s", "resolution", "range", "b0", "b1", "b2", "a1",
                                    "a2", "drop_at", "drop_for", "walk", "z1", "z2",
                                    "last_filtered", "last_reading")),
                ("saturated", _i64), ("normals", ctypes.POINTER(_d)), ("n_normals", _i64),
                ("i_normal", _i64)]


def _draws_per_reading(channel: SensorChannel) -> int:
    """The deviates one reading takes (random walk, noise, jitter: one each when on)."""
    return sum(1 for x in (channel.walk_sigma, channel.noise_sigma, channel.spec.jitter_s)
               if x)


class CompiledSensor:
    """``channel`` (None: a perfect sensor) written into ``struct`` for ``n_readings``
    readings of the C loop; :meth:`hand_back` copies the state back when it is done."""

    def __init__(self, channel: SensorChannel | None, n_readings: int, struct: SensorStruct):
        self.channel = channel
        self.struct = struct
        struct.active = int(channel is not None)
        if channel is None:
            return
        self._blocks: list[np.ndarray] = []
        self._rest = channel._normals.block[channel._normals.i:]
        need = _draws_per_reading(channel) * n_readings - self._rest.size
        for _ in range(max(0, math.ceil(need / _BLOCK))):
            self._blocks.append(channel._normals.rng.standard_normal(_BLOCK))
        self.normals = np.concatenate([self._rest, *self._blocks])
        self._spec_in(channel)
        self._state_in(channel)

    def _spec_in(self, channel: SensorChannel) -> None:
        spec, s = channel.spec, self.struct
        s.h, s.noise_sigma, s.walk_sigma = channel.h, channel.noise_sigma, channel.walk_sigma
        s.bias, s.bias_drift, s.jitter_s = spec.bias, spec.bias_drift, spec.jitter_s
        s.has_resolution, s.resolution = int(bool(spec.resolution)), spec.resolution
        s.has_range = int(spec.range is not None)
        s.range = 0.0 if spec.range is None else spec.range
        if channel._filter is not None:
            s.has_filter = 1
            (s.b0, s.b1, s.b2), (s.a1, s.a2) = channel._filter
        drop = spec.dropout
        if drop is not None:
            s.has_dropout, s.dropout_zero, s.drop_at = 1, int(drop.mode == "zero"), drop.at_s
            s.has_drop_end = int(drop.for_s is not None)
            s.drop_for = 0.0 if drop.for_s is None else drop.for_s
        s.normals = self.normals.ctypes.data_as(ctypes.POINTER(_d))
        s.n_normals, s.i_normal = self.normals.size, 0

    def _state_in(self, channel: SensorChannel) -> None:
        s = self.struct
        s.started, s.walk, s.saturated = int(channel._started), channel._walk, channel.saturated
        s.z1, s.z2 = channel._z
        s.last_filtered, s.last_reading = channel._last_filtered, channel._last_reading

    def hand_back(self) -> None:
        """The reading state, the saturations and the place in the deviates back into the
        channel (its generator is then where the Python channel's would be at the end)."""
        channel, s = self.channel, self.struct
        if channel is None:
            return
        channel._started, channel._walk, channel.saturated = bool(s.started), s.walk, s.saturated
        channel._z = (s.z1, s.z2)
        channel._last_filtered, channel._last_reading = s.last_filtered, s.last_reading
        used = int(s.i_normal)
        normals = channel._normals
        if used <= self._rest.size:
            normals.i += used
            return
        q, i = divmod(used - self._rest.size, _BLOCK)
        normals.block, normals.i = (self._blocks[q - 1], _BLOCK) if i == 0 else (
            self._blocks[q], i)
