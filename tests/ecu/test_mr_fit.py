"""Fit of eq. 4.1 to synthetic characterization data made by the forward model."""

from __future__ import annotations

import numpy as np
import pytest
from mr_synthetic import synthetic_arrays

from ecu.errors import FitError
from ecu.mr_fit import R2_GOAL, fit_mr_model
from ecu.mr_model import model_from_arrays

AMPLITUDE, FREQ = 0.025, 1.5  # m, Hz
CURRENTS = np.arange(0.0, 3.5 + 1e-9, 0.25)


def characterize(model, cycles: float = 2.0, dt: float = 1e-3):
    """Sinusoidal piston motion at every current; returns force, v, acc, current arrays."""
    w = 2 * np.pi * FREQ
    t = np.arange(0.0, cycles / FREQ, dt)
    v = AMPLITUDE * w * np.cos(w * t)
    acc = -AMPLITUDE * w * w * np.sin(w * t)
    cols = [(model.force(i, v, acc), v, acc, np.full_like(t, i)) for i in CURRENTS]
    return tuple(np.concatenate(c) for c in zip(*cols, strict=True))


def normalised_difference(fitted, true, force, v, i_max=3.5) -> float:
    """Largest coefficient difference, each a_i term scaled to the force it contributes."""
    v_s, f_s = np.max(np.abs(v)), np.max(np.abs(force))
    scale = np.array([f_s * v_s ** (2 - i) for i in range(6)] + [v_s, v_s * v_s])
    worst = 0.0
    for loop in ("upper", "lower"):
        d = (getattr(fitted, loop).as_array() - getattr(true, loop).as_array()) / scale
        d[0] *= i_max**2
        d[1] *= i_max
        worst = max(worst, float(np.max(np.abs(d))))
    return worst


@pytest.mark.parametrize("generic", [False, True])
def test_recovers_known_coefficients(generic):
    true = model_from_arrays(*synthetic_arrays(generic))
    force, v, acc, current = characterize(true)
    result = fit_mr_model(force, v, acc, current)
    assert normalised_difference(result.model, true, force, v) < 1e-6
    assert result.r2_min > 0.999999
    assert [q.current for q in result.per_current] == pytest.approx(CURRENTS)
    grid_v = np.linspace(-0.2, 0.2, 41)
    for acc_sign in (-1.0, 1.0):
        np.testing.assert_allclose(
            result.model.force(CURRENTS[:, None], grid_v, acc_sign),
            true.force(CURRENTS[:, None], grid_v, acc_sign),
            atol=1e-6 * np.max(np.abs(force)),
        )


def test_noisy_data_meets_the_goal():
    true = model_from_arrays(*synthetic_arrays(True))
    force, v, acc, current = characterize(true)
    rng = np.random.default_rng(7)
    noisy = force + 0.02 * np.std(force) * rng.standard_normal(force.size)
    result = fit_mr_model(noisy, v, acc, current)
    assert result.meets_goal()
    assert result.r2_min >= R2_GOAL
    # compared with the noise-free truth the model is far better than the noise
    err = result.model.force(current, v, acc) - force
    assert np.sqrt(np.mean(err**2)) < 0.25 * 0.02 * np.std(force)
    report = result.report()
    for q in result.per_current:
        assert f"{q.current:11.2f}" in report
    assert result.model.meta["fit_quality"][0]["current"] == 0.0


def test_fit_errors():
    true = model_from_arrays(*synthetic_arrays())
    force, v, acc, current = characterize(true)
    two = current <= 0.25
    with pytest.raises(FitError, match="3 currents"):
        fit_mr_model(force[two], v[two], acc[two], current[two])
    with pytest.raises(FitError, match="same length"):
        fit_mr_model(force[:-1], v, acc, current)
    bad = force.copy()
    bad[5] = np.nan
    with pytest.raises(FitError, match="not finite"):
        fit_mr_model(bad, v, acc, current)
    with pytest.raises(FitError, match="i_max"):
        fit_mr_model(force, v, acc, current * 2.0)
