"""``hil-run experiment hil-error``: the budget's runs, their changes against the simulation
and the estimator's errors (offline only here; the real-time rows need a bus)."""

from __future__ import annotations

import pytest

from paper.hil_error import CAUSES, ErrorOptions, run_hil_error


@pytest.fixture(scope="module")
def budget(tmp_path_factory):
    out = tmp_path_factory.mktemp("hil_error")
    return run_hil_error(ErrorOptions(out=out, c_duration=5.0, skip_realtime=True),
                         say=lambda _m: None), out


def test_every_offline_cause_ran_and_has_a_change(budget):
    results, out = budget
    offline = [c.key for c in CAUSES if c.config.get("offline", True)]
    for road in ("bump", "C"):
        rows = results["roads"][road]
        assert list(rows) == ["simulation", *offline]
        for key in offline:
            assert rows[key]["status"] == "completed", (road, key)
            assert abs(rows[key]["change_percent"]) < 20.0, (road, key)
    assert (out / "report.md").read_text().count("5.05") == 1


def test_a_constant_bias_leaves_the_estimates_as_they_were(budget):
    """The zero-g calibration at standstill takes the bias out: the estimator's errors with a
    20 mg bias equal the simulation's within a few per cent."""
    results, _ = budget
    for road in ("bump", "C"):
        rows = results["roads"][road]
        sim, biased = rows["simulation"]["estimator"], rows["sensor_bias"]["estimator"]
        for v in ("body_vel", "wheel_vel", "defl_vel"):
            assert biased[v]["rms_error"] == pytest.approx(sim[v]["rms_error"], rel=0.05,
                                                           abs=2e-4), (road, v)


def test_noise_adds_no_more_than_its_bound(budget):
    """Typical noise: the estimator's extra RMS error stays within three noise bounds."""
    results, _ = budget
    bound = results["noise_bound_m_s"]["typical"]
    for road in ("bump", "C"):
        rows = results["roads"][road]
        for v in ("body_vel", "wheel_vel", "defl_vel"):
            sim = rows["simulation"]["estimator"][v]["rms_error"]
            noisy = rows["sensor_noise_density"]["estimator"][v]["rms_error"]
            assert noisy**2 - sim**2 < (3 * bound[v]) ** 2, (road, v)
