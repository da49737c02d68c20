"""Back to back, from random states: the compiled ECU core (ecu/c/ecu_core.c) and the Python
core, started from the same random estimator state (loaded through the public
``load_state``) with random gains, a random law and random inputs, give the same commands
and end in the same state, bit for bit."""

from __future__ import annotations

import copy
import dataclasses
import struct

from hypothesis import given, settings
from hypothesis import strategies as st

from can_protocol.signals import SENSOR_SIGNALS, TRUE_VEL_SIGNALS
from ecu.compiled import CompiledCore
from ecu.core import EcuCore
from ecu.estimation import ComplementaryEstimator, IdealEstimator, ObserverState
from ecu.laws import make_law
from ecu.mr_model import MRInverseModel
from ecu.params import SuspensionParams

PARAMS = SuspensionParams()
MODEL = MRInverseModel.from_file()


def _num(lo: float, hi: float) -> st.SearchStrategy[float]:
    """Finite doubles in [lo, hi], exact zeros (the laws' boundaries) often."""
    return st.one_of(st.just(0.0), st.just(-0.0), st.floats(lo, hi, allow_nan=False))


@st.composite
def laws(draw):
    """Any law of ecu.laws with random options inside their ranges."""
    name = draw(st.sampled_from(["passive", "skyhook", "groundhook", "hybrid", "add",
                                 "sh-add", "wv", "wc", "mixed"]))
    options: dict = {}
    gain = st.floats(10.0, 2.0 * PARAMS.c_max)
    if name in ("skyhook", "groundhook", "hybrid"):
        options["mode"] = draw(st.sampled_from(["on-off", "continuous"]))
        options[{"skyhook": "c_sky", "groundhook": "c_gnd", "hybrid": "gain"}[name]] = (
            draw(gain))
    if name == "hybrid":
        options["weight"] = draw(st.floats(0.0, 1.0))
    if name == "passive":
        options["c"] = draw(st.floats(PARAMS.c_min, PARAMS.c_max))
        if draw(st.booleans()):
            options["current"] = draw(st.floats(0.0, PARAMS.i_max))
    if name == "sh-add":
        options["alpha"] = draw(st.floats(0.1, 100.0))
    return make_law(name, PARAMS, **options)


@st.composite
def estimators(draw):
    """A complementary estimator with random gains in a random state."""
    est = ComplementaryEstimator(
        defl_crossover=draw(st.floats(0.2, 20.0)), defl_damping=draw(st.floats(0.2, 2.0)),
        hp_cutoff=draw(st.floats(0.002, 1.0)), hp_damping=draw(st.floats(0.2, 2.0)),
        bias_cutoff=draw(st.floats(0.01, 2.0)), calibration_s=draw(st.floats(0.0, 0.05)))
    started = draw(st.booleans())
    value = _num(-50.0, 50.0)
    est.load_state(ObserverState(
        started=started, elapsed=draw(st.floats(0.0, 0.1)), x=draw(_num(-0.2, 0.2)),
        v=draw(value), b=draw(value), p=draw(value), w=draw(value), a_rel=draw(value),
        a_body=draw(value), offset=draw(st.none() | value), cal_sum=draw(value),
        cal_n=draw(st.integers(1 if started else 0, 10**6))))
    return est


def bits(values) -> list:
    """Exact doubles (0.0 and -0.0 apart), other values as they are."""
    return [struct.pack("<d", v) if isinstance(v, float) else v for v in values]


@settings(max_examples=300, deadline=None)
@given(law=laws(), mr=st.booleans(), ideal=st.booleans(), est=estimators(),
       steps=st.lists(st.tuples(_num(-300.0, 300.0), _num(-3000.0, 3000.0), _num(-0.3, 0.3),
                                _num(-5.0, 5.0), _num(-5.0, 5.0), _num(-5.0, 5.0),
                                st.sampled_from([0.0, 1e-3]) | st.floats(1e-5, 0.05)),
                      min_size=1, max_size=40))
def test_random_states_and_inputs_give_the_python_commands_and_state(law, mr, ideal, est,
                                                                     steps):
    ref = EcuCore(law, IdealEstimator() if ideal else est, MODEL if mr else None, PARAMS)
    fast = CompiledCore(copy.deepcopy(ref))
    names = SENSOR_SIGNALS + TRUE_VEL_SIGNALS if ideal else SENSOR_SIGNALS
    for *values, dt in steps:
        meas = values[: len(names)]
        want = ref.step(dict(zip(names, meas, strict=True)), dt)
        got = fast.step(meas, dt)
        assert bits(got) == bits(want)
    if not ideal:
        fast.store_state()
        assert (bits(dataclasses.astuple(fast.core.estimator.state()))
                == bits(dataclasses.astuple(ref.estimator.state())))
