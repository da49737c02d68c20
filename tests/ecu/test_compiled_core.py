"""The compiled ECU core (ecu/c/ecu_core.c) gives the Python core's commands bit for bit:
every law and mode, with and without the inverse MR model, through the calibration, the
boundaries (exact zeros, products exactly 0), beyond the model's velocity range, and
across a hand-over of the estimator state from Python to C and back."""

from __future__ import annotations

import copy
import struct

import numpy as np
import pytest

from ecu.compiled import CompiledCore, compiled_form
from ecu.core import EcuCore
from ecu.estimation import ComplementaryEstimator
from ecu.factory import build_core
from ecu.mr_model import MRInverseModel, model_from_arrays
from ecu.params import SuspensionParams

DT = 1e-3
#: (law, options): every law of ecu.laws, every mode.
LAWS = [
    ("passive", {}), ("passive", {"c": 2000.0, "current": 0.8}),
    ("skyhook", {}), ("skyhook", {"mode": "continuous", "c_sky": 2500.0}),
    ("groundhook", {}), ("groundhook", {"mode": "continuous"}),
    ("hybrid", {"weight": 0.3}), ("hybrid", {"mode": "continuous", "weight": 0.6}),
    ("add", {}), ("sh-add", {}), ("sh-add", {"alpha": 14.0}),
    ("wv", {}), ("wc", {}), ("mixed", {}),
]


def bits(values) -> list[bytes]:
    """The exact doubles (so 0.0 and -0.0, or two NaNs, are told apart)."""
    return [struct.pack("<d", float(v)) for v in values]


def measurements(seed: int, n: int) -> np.ndarray:
    """Accelerations [m/s2] and deflections [m] as a car gives them, with stretches of exact
    zeros (the laws' boundaries), a bias, and spikes far beyond the MR fit's velocity range."""
    rng = np.random.default_rng(seed)
    m = rng.normal(size=(n, 3)) * [3.0, 30.0, 0.01] + [0.2, 0.0, 0.001]
    m[n // 5: n // 5 + 50] = 0.0
    m[n // 2: n // 2 + 20, 1] *= 400.0  # a wheel hitting a kerb: |defl_vel| >> 0.5 m/s
    return m


def run_both(core: EcuCore, m: np.ndarray, dt: float = DT):
    ref = copy.deepcopy(core)
    fast = CompiledCore(core)
    for row in m:
        want = ref.step(dict(zip(("body_acc", "wheel_acc", "susp_defl"), row, strict=True)), dt)
        got = fast.step(row, dt)
        yield want, got


@pytest.mark.parametrize("mr", [True, False], ids=["mr", "ideal-damper"])
@pytest.mark.parametrize("name,options", LAWS, ids=[f"{n}{o or ''}" for n, o in LAWS])
def test_every_law_gives_the_python_commands_bit_for_bit(name, options, mr):
    core = build_core(name, params=SuspensionParams(), with_mr_model=mr, law_options=options)
    assert compiled_form(core) is None
    n_diff = n = 0
    for want, got in run_both(core, measurements(len(name), 6000)):
        n += 1
        n_diff += bits(want) != bits(got)
    assert n == 6000 and n_diff == 0


def test_the_inverse_model_agrees_on_synthetic_coefficients(synthetic_model):
    """Other coefficients than the shipped ones (a constant and a generic denominator), no
    velocity range: the same currents, so the C inverse is not tuned to one file."""
    core = EcuCore(build_core("mixed", with_mr_model=False).law, ComplementaryEstimator(),
                   synthetic_model)
    currents = [(want.current, got.current) for want, got in
                run_both(core, measurements(7, 4000))]
    assert bits(c for c, _ in currents) == bits(c for _, c in currents)
    assert len({c for c, _ in currents}) > 100  # the inverse worked, not a constant


def test_a_velocity_range_continues_the_model_in_c_as_in_python():
    base = MRInverseModel.from_file()
    arr = [np.array([base.upper.b, base.upper.c, base.upper.d]),
           np.array([base.lower.b, base.lower.c, base.lower.d])]
    narrow = model_from_arrays(*arr, i_max=base.i_max, v_range=(-0.05, 0.08))
    core = EcuCore(build_core("sh-add", with_mr_model=False).law, ComplementaryEstimator(),
                   narrow)
    pairs = list(run_both(core, measurements(3, 4000)))
    assert all(bits(w) == bits(g) for w, g in pairs)
    assert sum(abs(w.force_demand) > 0 and abs(w.force_demand / w.c_demand) > 0.08
               for w, _ in pairs) > 10  # the continuation beyond v_hi was exercised


def test_the_state_handed_over_mid_run_continues_exactly():
    """Python for the calibration, C for a while, Python again: the same commands as Python
    throughout (the hand-over a compiled offline loop makes after the standstill)."""
    m = measurements(11, 3000)
    ref = build_core("mixed")
    run = copy.deepcopy(ref)
    keys = ("body_acc", "wheel_acc", "susp_defl")
    want = [ref.step(dict(zip(keys, r, strict=True)), DT) for r in m]
    got = [run.step(dict(zip(keys, r, strict=True)), DT) for r in m[:1200]]
    fast = CompiledCore(run)
    got += [fast.step(r, DT) for r in m[1200:2000]]
    fast.store_state()
    got += [run.step(dict(zip(keys, r, strict=True)), DT) for r in m[2000:]]
    assert [bits(w) for w in want] == [bits(g) for g in got]


@pytest.mark.parametrize("name,options", LAWS[::3], ids=[n for n, _ in LAWS[::3]])
def test_the_ideal_estimator_passes_the_true_velocities_in_c_as_in_python(name, options):
    core = build_core(name, "ideal", law_options=options)
    keys = ("body_acc", "wheel_acc", "susp_defl", "body_vel", "wheel_vel", "defl_vel")
    m = np.column_stack([measurements(5, 3000), measurements(6, 3000) * [0.1, 0.05, 20.0]])
    ref, fast = copy.deepcopy(core), CompiledCore(core)
    assert fast.names == keys
    want = [ref.step(dict(zip(keys, r, strict=True)), DT) for r in m]
    got = [fast.step(r, DT) for r in m]
    assert [bits(w) for w in want] == [bits(g) for g in got]


class _OwnEstimator(ComplementaryEstimator):
    kind = "own"


def test_a_core_without_a_compiled_form_says_why():
    core = build_core("mixed")
    core.estimator = _OwnEstimator()
    assert "own estimator" in compiled_form(core)
    with pytest.raises(ValueError, match="own estimator"):
        CompiledCore(core)
