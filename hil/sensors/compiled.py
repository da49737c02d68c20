"""The sensors compiled (``hil/sensors/c/sensor_channel.c``): the state of a
:class:`SensorChannel` copied into the C struct and back, and the normal deviates it will
draw, drawn beforehand from its own generator in the same blocks, so that the compiled
readings are the Python ones bit for bit."""

from __future__ import annotations

import ctypes
from pathlib import Path

from hil.sensors.channel import ChannelParams, ChannelState, SensorChannel
from native_lib import check_layout, read_layout

__all__ = ["C_DIR", "SOURCES", "CompiledSensor", "SensorStruct", "check_library"]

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


def check_library(lib: ctypes.CDLL) -> None:
    """Check a library holding sensor_channel.c against :class:`SensorStruct` (raises
    native_lib.NativeLayoutError)."""
    check_layout(read_layout(lib, "hil_sensor_layout"), {"hil_sensor": SensorStruct})


def _draws_per_reading(params: ChannelParams) -> int:
    """The deviates one reading takes (random walk, noise, jitter: one each when on)."""
    return sum(1 for x in (params.walk_sigma, params.noise_sigma, params.spec.jitter_s) if x)


class CompiledSensor:
    """``channel`` (None: a perfect sensor) written into ``struct`` for ``n_readings``
    readings of the C loop; :meth:`hand_back` copies the state back when it is done."""

    def __init__(self, channel: SensorChannel | None, n_readings: int, struct: SensorStruct):
        self.channel = channel
        self.struct = struct
        struct.active = int(channel is not None)
        if channel is None:
            return
        params = channel.params()
        self.normals = channel.deviates(_draws_per_reading(params) * n_readings)
        self._params_in(params)
        self._state_in(channel.state())

    def _params_in(self, params: ChannelParams) -> None:
        spec, s = params.spec, self.struct
        s.h, s.noise_sigma, s.walk_sigma = params.h, params.noise_sigma, params.walk_sigma
        s.bias, s.bias_drift, s.jitter_s = spec.bias, spec.bias_drift, spec.jitter_s
        s.has_resolution, s.resolution = int(bool(spec.resolution)), spec.resolution
        s.has_range = int(spec.range is not None)
        s.range = 0.0 if spec.range is None else spec.range
        if params.biquad is not None:
            s.has_filter = 1
            (s.b0, s.b1, s.b2), (s.a1, s.a2) = params.biquad
        drop = spec.dropout
        if drop is not None:
            s.has_dropout, s.dropout_zero, s.drop_at = 1, int(drop.mode == "zero"), drop.at_s
            s.has_drop_end = int(drop.for_s is not None)
            s.drop_for = 0.0 if drop.for_s is None else drop.for_s
        s.normals = self.normals.ctypes.data_as(ctypes.POINTER(_d))
        s.n_normals, s.i_normal = self.normals.size, 0

    def _state_in(self, state: ChannelState) -> None:
        s = self.struct
        s.started, s.walk, s.saturated = int(state.started), state.walk, state.saturated
        s.z1, s.z2 = state.z
        s.last_filtered, s.last_reading = state.last_filtered, state.last_reading

    def hand_back(self) -> None:
        """The reading state, the saturations and the place in the deviates back into the
        channel (its deviates then go on where the Python channel's would)."""
        channel, s = self.channel, self.struct
        if channel is None:
            return
        channel.load_state(ChannelState(bool(s.started), s.walk, s.saturated, (s.z1, s.z2),
                                        s.last_filtered, s.last_reading))
        channel.skip_deviates(int(s.i_normal))
