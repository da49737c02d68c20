"""EcuCore: estimation -> law -> command, with the ideal estimator."""

from __future__ import annotations

import math

import pytest

from ecu.core import Command, EcuCore
from ecu.errors import MeasurementError
from ecu.estimation import make_estimator
from ecu.laws import LAW_NAMES, make_law
from ecu.params import SuspensionParams

P = SuspensionParams()
MEAS = {
    "body_acc": 1.5,
    "wheel_acc": -4.0,
    "susp_defl": -0.004,
    "body_vel": 0.05,
    "wheel_vel": -0.15,
    "defl_vel": 0.2,
}


def test_step_ideal_damper():
    core = EcuCore(make_law("wv", P), make_estimator("ideal"), None, P)
    cmd = core.step(MEAS, 1e-3)
    assert isinstance(cmd, Command)
    assert cmd.c_demand == P.c_max  # 0.05 * 0.2 >= 0
    assert cmd.force_demand == pytest.approx(P.c_max * 0.2)
    assert cmd.current == 0.0
    assert core.signals["defl_vel"] == 0.2


def test_step_matches_law_for_every_name():
    for name in LAW_NAMES:
        law = make_law(name, P)
        core = EcuCore(law, make_estimator("ideal"))
        assert core.step(MEAS, 1e-3).c_demand == law.demand(MEAS)


def test_fixed_current_passive():
    core = EcuCore(make_law("passive", P, current=0.75), make_estimator("ideal"))
    cmd = core.step(MEAS, 1e-3)
    assert cmd.current == 0.75
    assert cmd.c_demand == P.c_passive


@pytest.mark.parametrize("bad", [math.nan, math.inf, "x"])
def test_bad_measurement_raises_and_keeps_state(bad):
    core = EcuCore(make_law("mixed", P), make_estimator("ideal"))
    first = core.step(MEAS, 1e-3)
    with pytest.raises(MeasurementError):
        core.step({**MEAS, "body_vel": bad}, 1e-3)
    assert core.last == first


def test_missing_signal():
    core = EcuCore(make_law("mixed", P), make_estimator("ideal"))
    with pytest.raises(MeasurementError, match="wheel_vel"):
        core.step({k: v for k, v in MEAS.items() if k != "wheel_vel"}, 1e-3)
    # the complementary estimator needs only the three sensed signals
    real = EcuCore(make_law("mixed", P), make_estimator("complementary"))
    assert real.needs == {"body_acc", "wheel_acc", "susp_defl"}
    real.step({k: MEAS[k] for k in real.needs}, 1e-3)
