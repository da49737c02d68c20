"""Polynomial MR model (eq. 4.1) and its inverse (eq. 4.2)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mr_synthetic import synthetic_arrays

from ecu.errors import CoefficientFileError, ParameterError
from ecu.mr_model import DEFAULT_PATH, MRInverseModel, model_from_arrays

GRID_I = np.arange(0.0, 3.5 + 1e-9, 0.25)
GRID_V = np.concatenate([-np.geomspace(0.5, 0.002, 12), np.geomspace(0.002, 0.5, 12)])


def direct_force(arr: np.ndarray, current: float, v: float) -> float:
    """Eq. 4.1 evaluated term by term, independently of the model class."""
    a = [arr[0, i] * current**2 + arr[1, i] * current + arr[2, i] for i in range(8)]
    return sum(a[i] * v**i for i in range(6)) / (v**2 + a[6] * v + a[7])


@pytest.mark.parametrize("generic", [False, True])
def test_forward_matches_eq_4_1_and_picks_the_loop(generic):
    upper, lower = synthetic_arrays(generic)
    model = model_from_arrays(upper, lower)
    for current in (0.0, 1.3, 3.5):
        for v in (-0.2, 0.0, 0.07):
            assert model.force(current, v, -2.0) == pytest.approx(direct_force(upper, current, v))
            assert model.force(current, v, 2.0) == pytest.approx(direct_force(lower, current, v))
            assert model.force(current, v, 0.0) == pytest.approx(direct_force(lower, current, v))
            assert model.force_scalar(current, v, -2.0) == pytest.approx(
                direct_force(upper, current, v)
            )


def _monotone_in_current(model: MRInverseModel, v: float, acc: float) -> bool:
    f = model.force(np.linspace(0.0, model.i_max, 701), v, acc)
    step = np.diff(f)
    return bool(np.all(step > 0) or np.all(step < 0))


def test_round_trip_on_grid(synthetic_model):
    """forward(I) then inverse returns I within 1 % wherever F(I) is monotone."""
    checked = 0
    for acc in (-3.0, 3.0):
        for v in GRID_V:
            if not _monotone_in_current(synthetic_model, v, acc):
                continue
            forces = synthetic_model.force(GRID_I, v, acc)
            back = synthetic_model.current(forces, v, acc)
            assert np.all(np.abs(back - GRID_I) <= 0.01 * GRID_I + 1e-9), (v, acc, back)
            for current, force in zip(GRID_I, forces, strict=True):
                assert synthetic_model.current_scalar(force, v, acc) == pytest.approx(
                    current, rel=0.01, abs=1e-9
                )
            checked += 1
    assert checked >= 40  # the grid is (almost) all invertible for this damper


def brute_force_current(model: MRInverseModel, force: float, v: float, acc: float) -> float:
    grid = np.linspace(0.0, model.i_max, 35001)
    return float(grid[np.argmin(np.abs(model.force(grid, v, acc) - force))])


@pytest.mark.parametrize(
    "force_factor", [-1.0, -0.2, 0.0, 0.5, 1.5, 4.0], ids=lambda x: f"F={x}*Fmax"
)
def test_unreachable_demand_maps_to_nearest_reachable(synthetic_model, force_factor):
    for v in (-0.25, -0.03, 0.01, 0.2):
        for acc in (-1.0, 1.0):
            demand = force_factor * synthetic_model.force(3.5, v, acc)
            got = synthetic_model.current(demand, v, acc)
            best = brute_force_current(synthetic_model, demand, v, acc)
            err_got = abs(synthetic_model.force(got, v, acc) - demand)
            err_best = abs(synthetic_model.force(best, v, acc) - demand)
            assert err_got <= err_best + 1e-6
    # wrong sign for v -> the softest force (0 A); beyond the 3.5 A force -> 3.5 A
    assert synthetic_model.current(-500.0, 0.2, 1.0) == 0.0
    assert synthetic_model.current(1e5, 0.2, 1.0) == 3.5


def test_degenerate_linear_case():
    """a_i linear in I (all b_i = 0) and a current-free denominator: eq. 4.2 is linear."""
    upper, lower = synthetic_arrays(False)
    upper[0, :] = 0.0
    lower[0, :] = 0.0
    model = model_from_arrays(upper, lower)
    for v in (-0.2, 0.05, 0.3):
        for current in (0.0, 0.8, 2.9, 3.5):
            force = model.force(current, v, 1.0)
            assert model.current(force, v, 1.0) == pytest.approx(current, abs=1e-9)
            assert model.current_scalar(force, v, 1.0) == pytest.approx(current, abs=1e-9)


def test_scalar_and_vector_agree(synthetic_model):
    rng = np.random.default_rng(42)
    f = rng.uniform(-4000, 4000, 500)
    v = rng.uniform(-0.6, 0.6, 500)
    acc = rng.uniform(-10, 10, 500)
    vec = synthetic_model.current(f, v, acc)
    sca = np.array([synthetic_model.current_scalar(*x) for x in zip(f, v, acc, strict=True)])
    np.testing.assert_allclose(vec, sca, rtol=0, atol=1e-12)
    assert isinstance(synthetic_model.current(100.0, 0.1, 1.0), float)
    assert isinstance(synthetic_model.force(1.0, 0.1, 1.0), float)
    assert synthetic_model.current(f.reshape(50, 10), v.reshape(50, 10), 1.0).shape == (50, 10)


wild = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)


@settings(max_examples=300, deadline=None)
@given(wild, st.floats(-20, 20), st.floats(-1e4, 1e4), st.booleans())
def test_inverse_never_nan_and_within_limits(force, v, acc, generic):
    model = model_from_arrays(*synthetic_arrays(generic))
    for current in (model.current(force, v, acc), model.current_scalar(force, v, acc)):
        assert not math.isnan(current)
        assert 0.0 <= current <= model.i_max


coef = st.floats(-1e3, 1e3, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(st.lists(coef, min_size=48, max_size=48), wild, st.floats(-5, 5), st.floats(-5, 5))
def test_inverse_never_nan_for_arbitrary_coefficients(values, force, v, acc):
    arr = np.array(values).reshape(2, 3, 8)
    model = model_from_arrays(arr[0], arr[1])
    for current in (model.current(force, v, acc), model.current_scalar(force, v, acc)):
        assert not math.isnan(current)
        assert 0.0 <= current <= model.i_max


def test_non_finite_inputs_give_zero(synthetic_model):
    assert synthetic_model.current_scalar(math.nan, 0.1, 1.0) == 0.0
    assert synthetic_model.current_scalar(100.0, math.inf, 1.0) == 0.0
    np.testing.assert_array_equal(
        synthetic_model.current(np.array([math.nan, 100.0]), np.array([0.1, math.nan]), 1.0),
        [0.0, 0.0],
    )


def test_file_round_trip(tmp_path, synthetic_model):
    path = synthetic_model.to_file(tmp_path / "coef.json")
    loaded = MRInverseModel.from_file(path)
    assert loaded == synthetic_model
    assert loaded.force(2.0, 0.1, -1.0) == synthetic_model.force(2.0, 0.1, -1.0)


def test_bad_files_name_the_file(tmp_path):
    bad = tmp_path / "broken.json"
    bad.write_text("{not json")
    with pytest.raises(CoefficientFileError, match="broken.json"):
        MRInverseModel.from_file(bad)
    with pytest.raises(CoefficientFileError, match="missing.json"):
        MRInverseModel.from_file(tmp_path / "missing.json")
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"format": "something else"}))
    with pytest.raises(CoefficientFileError, match="other.json"):
        MRInverseModel.from_file(other)
    model = model_from_arrays(*synthetic_arrays())
    short = model.to_dict()
    short["upper"]["b"] = [1.0, 2.0]
    (tmp_path / "short.json").write_text(json.dumps(short))
    with pytest.raises(CoefficientFileError, match="short.json"):
        MRInverseModel.from_file(tmp_path / "short.json")


def test_bad_coefficients_rejected():
    upper, lower = synthetic_arrays()
    with pytest.raises(ParameterError):
        model_from_arrays(upper[:, :7], lower)
    upper[1, 3] = math.nan
    with pytest.raises(ParameterError):
        model_from_arrays(upper, lower)


def test_default_path():
    assert DEFAULT_PATH.name == "mr_coefficients.json"
    assert DEFAULT_PATH.parent.name == "data"


def test_velocity_range_continues_as_equivalent_damper(tmp_path):
    upper, lower = synthetic_arrays(True)
    model = model_from_arrays(upper, lower, v_range=(-0.15, 0.2))
    plain = model_from_arrays(upper, lower)
    for acc in (-1.0, 1.0):
        assert model.force(2.0, 0.1, acc) == plain.force(2.0, 0.1, acc)  # inside: unchanged
        assert model.force(2.0, 0.5, acc) == pytest.approx(2.5 * plain.force(2.0, 0.2, acc))
        assert model.force_scalar(2.0, -0.6, acc) == pytest.approx(
            4.0 * plain.force(2.0, -0.15, acc)
        )
        for v in (-0.6, -0.16, 0.25, 0.9):
            forces = model.force(GRID_I, v, acc)
            np.testing.assert_allclose(model.current(forces, v, acc), GRID_I, atol=1e-9)
            for current, force in zip(GRID_I, forces, strict=True):
                assert model.current_scalar(force, v, acc) == pytest.approx(current, abs=1e-9)
    loaded = MRInverseModel.from_file(model.to_file(tmp_path / "m.json"))
    assert loaded.v_range == (-0.15, 0.2)
    with pytest.raises(ParameterError):
        model_from_arrays(upper, lower, v_range=(0.1, 0.2))


def test_shipped_file_round_trip_and_limits():
    """The shipped (rig-fitted) model: forward then inverse returns I within 1 % where
    F(I) is monotone inside the fitted velocity range, and stays in [0, I_max]."""
    model = MRInverseModel.from_file()
    lo, hi = model.v_range
    checked = 0
    for acc in (-2.0, 2.0):
        for v in np.concatenate([np.linspace(lo, -0.02, 25), np.linspace(0.02, hi, 25)]):
            if not _monotone_in_current(model, v, acc):
                continue
            back = model.current(model.force(GRID_I, v, acc), v, acc)
            assert np.all(np.abs(back - GRID_I) <= 0.01 * GRID_I + 1e-6), (v, acc)
            checked += 1
    assert checked >= 60
    rng = np.random.default_rng(3)
    out = model.current(rng.normal(0, 5000, 20000), rng.normal(0, 1.0, 20000),
                        rng.normal(0, 50, 20000))
    assert np.all((out >= 0.0) & (out <= model.i_max))
