"""The road inside the step: with ``zr_rate`` the plant integrates the road with its slope
and its outputs are those of the step's end, so the passive bump tire load matches the
continuous linear quarter car (scipy lsim on a road sampled 100 times finer)."""

from __future__ import annotations

import numpy as np
import pytest
from plant_sim import Plant, bump_road, quarter_car_matrices
from scipy import signal

from hil.config import RunConfig
from hil.run import execute

KU = 192000.0
H = 1e-3
DURATION = 5.0


def reference_tire_load(t_out: np.ndarray, fine: int = 100) -> np.ndarray:
    """ku (zu - zr) of the linear passive quarter car at ``t_out`` (Table 2 parameters),
    the road sampled every H / fine seconds."""
    a, b = quarter_car_matrices()
    c = np.array([[0.0, 0.0, KU, 0.0]])
    t = np.arange(int(round(DURATION / H)) * fine + 1) * (H / fine)
    zr = bump_road(t)
    _, y, _ = signal.lsim((a, b[:, None], c, np.array([[-KU]])), zr, t)
    return np.interp(t_out, t, y)


@pytest.fixture(scope="module")
def reference() -> np.ndarray:
    return reference_tire_load(np.arange(1, int(round(DURATION / H)) + 1) * H)


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def test_the_reference_is_the_figure_of_the_issue(reference):
    assert rms(reference) == pytest.approx(507.4, abs=0.5)


def fmu_tire_load(with_rate: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tire load and wheel position read after each doStep (the bench's order: inputs of
    the step, doStep, outputs), and the road at each step's end."""
    n = int(round(DURATION / H))
    zr = bump_road(np.arange(n + 1) * H)
    tire, zu = np.empty(n), np.empty(n)
    with Plant() as p:
        p.init()
        for k in range(n):
            p.set(zr=zr[k], **({"zr_rate": (zr[k + 1] - zr[k]) / H} if with_rate else {}))
            p.step(H)
            tire[k], zu[k] = p.get("tire_load", "wheel_pos")
    return tire, zu, zr[1:]


@pytest.mark.parametrize("with_rate", [True, False])
def test_tire_load_is_evaluated_with_the_road_of_the_steps_end(with_rate):
    tire, zu, zr_end = fmu_tire_load(with_rate)
    if with_rate:
        assert np.allclose(tire, KU * (zu - zr_end), rtol=0, atol=1e-9)
    else:  # the road held: the output is referred to the road of the step's start
        assert not np.allclose(tire, KU * (zu - zr_end), rtol=0, atol=1e-3)


def test_fmu_with_zr_rate_matches_the_continuous_reference(reference):
    tire, _, _ = fmu_tire_load(True)
    assert rms(tire) == pytest.approx(rms(reference), rel=2e-3)
    assert rms(tire - reference) < 5e-3 * rms(reference)
    held, _, _ = fmu_tire_load(False)  # the old way: about 2 % low
    assert rms(held) < 0.985 * rms(reference)


def test_bench_passive_bump_tire_load_within_0_2_percent(tmp_path, reference):
    """hil-run --offline, passive damper, bump at 10 m/s: the bench writes zr_rate each tick."""
    cfg = RunConfig(road="bump", controller="passive", damper="passive", offline=True,
                    compare=None, plots=False, quiet=True, out=tmp_path / "run")
    summary = execute(cfg, say=lambda _m: None)
    assert summary["metrics"]["tire_load_rms"] == pytest.approx(rms(reference), rel=2e-3)
