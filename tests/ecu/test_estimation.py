"""Velocity estimation from body/wheel acceleration and deflection, on a class C road."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from ecu.errors import MeasurementError, ParameterError, UnknownEstimatorError
from ecu.estimation import ComplementaryEstimator, IdealEstimator, make_estimator, noise_bound
from ecu.params import SuspensionParams

DT = 1e-3
P = SuspensionParams()
OUTPUTS = ("body_acc", "wheel_acc", "susp_defl", "body_vel", "wheel_vel", "defl_vel")


def class_c_road(duration: float, speed: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """ISO 8608 class C road height [m] at 1 kHz: white noise through a first-order filter.

    zr' = -2 pi n00 v zr + w, with w white of one-sided PSD 4 pi^2 Gq(n0) n0^2 v, gives the
    one-sided displacement PSD Gq(n) = Gq(n0) (n / n0)^-2 above the cut-off n00 = 0.011 1/m.
    """
    gq0, n0, n00 = 256e-6, 0.1, 0.011
    t = np.arange(int(round(duration / DT)) + 1) * DT
    psd_w = 4 * np.pi**2 * gq0 * n0**2 * speed
    w = np.random.default_rng(seed).standard_normal(t.size) * np.sqrt(psd_w / (2 * DT))
    lowpass = signal.StateSpace([[-2 * np.pi * n00 * speed]], [[1.0]], [[1.0]], [[0.0]])
    return t, signal.lsim(lowpass, w, t)[1]


def quarter_car(p: SuspensionParams, c: float, t: np.ndarray, road: np.ndarray) -> dict:
    """Linear passive quarter car, state [zs, zu, zs', zu'], outputs named as OUTPUTS."""
    a = np.array(
        [
            [0, 0, 1, 0],
            [0, 0, 0, 1],
            [-p.ks / p.ms, p.ks / p.ms, -c / p.ms, c / p.ms],
            [p.ks / p.mu, -(p.ks + p.ku) / p.mu, c / p.mu, -c / p.mu],
        ]
    )
    b = np.array([[0.0], [0.0], [0.0], [p.ku / p.mu]])
    cc = np.vstack([a[2], a[3], [1, -1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [0, 0, 1, -1]])
    d = np.vstack([b[2], b[3], [0.0], [0.0], [0.0], [0.0]])
    _, y, _ = signal.lsim(signal.StateSpace(a, b, cc, d), road, t)
    return {name: y[:, i] for i, name in enumerate(OUTPUTS)}


def run(estimator, y: dict, body_acc_bias: float = 0.0, wheel_acc_bias: float = 0.0,
        standstill: dict | None = None) -> dict:
    """The estimates along ``y``, after a standstill of 1 s (the zero-g calibration) whose
    samples are the biases plus ``standstill``'s noise arrays, if given."""
    n0 = int(round(estimator.calibration_s / DT))
    still = standstill or {k: np.zeros(n0) for k in ("body_acc", "wheel_acc", "susp_defl")}
    for ab, aw, x in zip(still["body_acc"], still["wheel_acc"], still["susp_defl"],
                         strict=True):
        estimator.update(ab + body_acc_bias, aw + wheel_acc_bias, x, DT)
    est = {k: np.empty_like(y["body_vel"]) for k in ("body_vel", "wheel_vel", "defl_vel")}
    for i, (ab, aw, x) in enumerate(
        zip(y["body_acc"], y["wheel_acc"], y["susp_defl"], strict=True)
    ):
        out = estimator.update(ab + body_acc_bias, aw + wheel_acc_bias, x, DT)
        for k in est:
            est[k][i] = out[k]
    return est


@pytest.fixture(scope="module")
def road_response():
    t, road = class_c_road(60.0, 10.0, seed=8608)
    return t, quarter_car(P, P.c_passive, t, road)


def test_class_c_road_rms_error_below_10_percent(road_response):
    t, y = road_response
    est = run(ComplementaryEstimator(), y)
    settled = t >= 25.0  # > 2 time constants of the 0.02 Hz high-pass after the start
    for name in ("body_vel", "wheel_vel", "defl_vel"):
        truth = y[name][settled]
        err = est[name][settled] - truth
        ratio = np.sqrt(np.mean(err**2)) / np.sqrt(np.mean(truth**2))
        assert ratio < 0.10, (name, ratio)
    # the deflection velocity (what the damper force depends on) is far better
    err = est["defl_vel"][settled] - y["defl_vel"][settled]
    assert np.sqrt(np.mean(err**2)) < 0.01 * np.sqrt(np.mean(y["defl_vel"][settled] ** 2))


def test_accelerometer_bias_does_not_drift(road_response):
    """A constant accelerometer bias b (body, then wheel) from the start: the estimator is
    linear, so its effect adds on. body_vel is not touched at all (the high-pass starts at
    rest on the first sample); defl_vel has a transient that the bias state removes within a
    few 1 / wb, then no offset (the old second-order observer kept l1 b / l2 for ever)."""
    t, y = road_response
    bias = 0.2  # m/s2, about 20 mg: a typical MEMS zero-g offset
    clean = run(ComplementaryEstimator(), y)
    for biased in (run(ComplementaryEstimator(), y, body_acc_bias=bias),
                   run(ComplementaryEstimator(), y, wheel_acc_bias=bias)):
        delta = {k: biased[k] - v for k, v in clean.items()}
        assert np.max(np.abs(delta["body_vel"])) < 1e-9 * bias
        old_offset = 2 * 0.7 * bias / (2 * np.pi * 2.0)  # l1 b / l2 of the old observer
        assert np.max(np.abs(delta["defl_vel"])) < 2 * old_offset
        assert np.max(np.abs(delta["defl_vel"][t >= 10.0])) < 1e-3 * old_offset


def noisy(n: int, seed: int, rho_b: float, rho_w: float, rho_x: float) -> dict:
    rng = np.random.default_rng(seed)
    sigma = 1.0 / np.sqrt(2 * DT)  # one-sided density 1 at the sample rate
    return {"body_acc": rho_b * sigma * rng.standard_normal(n),
            "wheel_acc": rho_w * sigma * rng.standard_normal(n),
            "susp_defl": rho_x * sigma * rng.standard_normal(n), "body_vel": np.zeros(n)}


RHO_B = RHO_W = 150e-6 * 9.80665  # typical accelerometers [m/s2/sqrt(Hz)]
RHO_X = 2.2e-6  # typical height sensor [m/sqrt(Hz)]


def test_noise_stays_within_the_stated_bound():
    """White noise on the three sensors (typical-preset densities, a car at rest, the
    standstill calibration noisy too): the RMS velocity errors match :func:`noise_bound`
    (continuous filters) within 10 % once the start has faded."""
    e = ComplementaryEstimator()
    still = noisy(int(round(e.calibration_s / DT)), 1, RHO_B, RHO_W, RHO_X)
    est = run(e, noisy(int(600.0 / DT), 18, RHO_B, RHO_W, RHO_X), standstill=still)
    bound = noise_bound(e, RHO_B, RHO_W, RHO_X)
    settled = slice(int(100.0 / DT), None)  # the 0.02 Hz high-pass has forgotten its start
    for name in ("body_vel", "wheel_vel", "defl_vel"):
        measured = float(np.sqrt(np.mean(est[name][settled] ** 2)))
        assert measured == pytest.approx(bound[name], rel=0.10), name


@pytest.mark.parametrize("seed", range(5))
def test_the_calibration_averages_the_noise_away(seed):
    """The start: the zero-g level is the mean of the standstill's samples, so the body
    velocity error of the first 20 s stays within a few noise bounds (one noisy sample as
    the level, 1 / sqrt(N) more offset, would give about 70 bounds)."""
    e = ComplementaryEstimator()
    still = noisy(int(round(e.calibration_s / DT)), 100 + seed, RHO_B, RHO_W, RHO_X)
    est = run(e, noisy(int(20.0 / DT), 200 + seed, RHO_B, RHO_W, RHO_X), standstill=still)
    bound = noise_bound(e, RHO_B, RHO_W, RHO_X)["body_vel"]
    assert np.max(np.abs(est["body_vel"])) < 10 * bound


def test_reset_and_first_sample():
    e = ComplementaryEstimator()
    first = e.update(1.0, 2.0, 0.01, DT)
    assert first["defl_vel"] == 0.0 and first["body_vel"] == 0.0
    assert first["susp_defl"] == 0.01 and first["body_acc"] == 1.0 and first["wheel_acc"] == 2.0
    e.update(1.0, 2.0, 0.01, DT)
    e.reset()
    assert e.update(1.0, 2.0, 0.01, DT) == first


def test_ideal_passes_true_velocities():
    meas = dict(zip(OUTPUTS, (1.0, 2.0, 0.01, 0.3, -0.1, 0.4), strict=True))
    e = make_estimator("ideal")
    assert isinstance(e, IdealEstimator)
    assert e.update_from(meas, DT) == meas
    assert e.update(1.0, 2.0, 0.01, DT, body_vel=0.3, wheel_vel=-0.1, defl_vel=0.4) == meas
    with pytest.raises(MeasurementError):
        e.update(1.0, 2.0, 0.01, DT)


def test_factory_errors():
    with pytest.raises(UnknownEstimatorError, match="complementary"):
        make_estimator("kalman")
    with pytest.raises(ParameterError):
        make_estimator("complementary", hp_cutoff=0.0)
    with pytest.raises(ParameterError):
        make_estimator("ideal", hp_cutoff=0.1)
