"""The closed loop at the default 1 ms step against a ten times finer one: with the road
ramped inside each step (the FMU's zr_rate input) the MR damper's bump run is converged,
which the paper experiment's step check relies on (docs/paper-comparison.md)."""

import pytest

from hil.config import RunConfig
from hil.run import execute


def _bump_rms(tmp_path, controller: str, rate_hz: float) -> float:
    cfg = RunConfig(offline=True, road="bump", controller=controller, damper="mr",
                    sensors="estimated", rate_hz=rate_hz, compare=None, plots=False,
                    quiet=True, out=tmp_path / f"{controller}_{rate_hz:g}")
    s = execute(cfg, say=lambda _m: None)
    assert s["status"] == "completed"
    return s["metrics"]["body_acc_rms"]


@pytest.mark.parametrize("controller", ["mixed", "sh-add"])
def test_mr_bump_at_1_khz_is_within_1_percent_of_10_khz(tmp_path, controller):
    coarse = _bump_rms(tmp_path, controller, 1000.0)
    fine = _bump_rms(tmp_path, controller, 10000.0)
    assert coarse == pytest.approx(fine, rel=0.01)
