"""Back to back, from random specs and states: a compiled sensor (hil/sensors/c/
sensor_channel.c, fed through the channel's public ``params``, ``state`` and ``deviates``)
and the Python :class:`SensorChannel` on the same generator give the same readings and end in
the same state, bit for bit, and the Python channel then goes on reading as if it had read
them all itself."""

from __future__ import annotations

import ctypes
import struct

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.loop.compiled import library
from hil.sensors.channel import SensorChannel
from hil.sensors.compiled import CompiledSensor, SensorStruct
from hil.sensors.spec import ChannelSpec, Dropout

H = 1e-3


def _off_or(strategy: st.SearchStrategy[float]) -> st.SearchStrategy[float]:
    return st.just(0.0) | strategy


specs = st.builds(
    ChannelSpec,
    noise_density=_off_or(st.floats(1e-6, 1.0)), bias=st.floats(-1.0, 1.0),
    bias_drift=st.floats(-0.1, 0.1), bias_walk=_off_or(st.floats(1e-6, 0.1)),
    bandwidth_hz=st.none() | st.floats(1.0, 400.0), resolution=_off_or(st.floats(1e-5, 0.1)),
    range=st.none() | st.floats(0.05, 20.0), jitter_s=_off_or(st.floats(1e-7, 0.5 * H)),
    dropout=st.none() | st.builds(Dropout, at_s=st.floats(0.0, 3.0),
                                  for_s=st.none() | st.floats(1e-3, 1.0),
                                  mode=st.sampled_from(["stuck", "zero"])))


def bits(values) -> list:
    return [struct.pack("<d", v) if isinstance(v, float) else v for v in values]


def state_bits(channel: SensorChannel) -> list:
    s = channel.state()
    return bits([s.started, s.walk, s.saturated, *s.z, s.last_filtered, s.last_reading])


def compiled_read(channel: SensorChannel, values: list[float], k0: int) -> list[float]:
    """``values`` read by the C sensor at ticks k0, k0 + 1, ..., its state handed back."""
    read = library().hil_sensor_read
    read.argtypes = [ctypes.POINTER(SensorStruct), ctypes.c_double, ctypes.c_double]
    read.restype = ctypes.c_double
    sensor = CompiledSensor(channel, len(values), SensorStruct())
    out = [read(ctypes.byref(sensor.struct), x, (k0 + k) * H) for k, x in enumerate(values)]
    sensor.hand_back()
    return out


@settings(max_examples=150, deadline=None)
@given(spec=specs, seed=st.integers(0, 2**32 - 1), warm=st.integers(0, 3000),
       values=st.lists(st.floats(-30.0, 30.0), min_size=1, max_size=1500),
       after=st.lists(st.floats(-30.0, 30.0), min_size=1, max_size=20))
def test_random_specs_and_states_give_the_python_readings(spec, seed, warm, values, after):
    ref = SensorChannel(spec, H, np.random.default_rng(seed))
    twin = SensorChannel(spec, H, np.random.default_rng(seed))
    for k in range(warm):  # a random state, a random place in the deviates' blocks
        x = np.sin(0.01 * k)
        assert bits([ref.read(x, k * H)]) == bits([twin.read(x, k * H)])
    want = [ref.read(x, (warm + k) * H) for k, x in enumerate(values)]
    got = compiled_read(twin, values, warm)
    assert bits(got) == bits(want)
    assert state_bits(twin) == state_bits(ref)
    k1 = warm + len(values)
    assert (bits([twin.read(x, (k1 + k) * H) for k, x in enumerate(after)])
            == bits([ref.read(x, (k1 + k) * H) for k, x in enumerate(after)]))
