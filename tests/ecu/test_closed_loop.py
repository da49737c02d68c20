"""EcuCore in the loop with the quarter-car FMU: the MR inverse model tracks the demand.

Offline, one tick of actuation delay as on the bench, class C road at 10 m/s.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_estimation import class_c_road

from ecu.core import EcuCore
from ecu.estimation import make_estimator
from ecu.laws import make_law
from ecu.mr_model import MRInverseModel
from ecu.params import SuspensionParams

pytest.importorskip("fmpy")
fmu_plant = pytest.importorskip("hil.plant.fmu")
plant_fmu = pytest.importorskip("plant_fmu")

DT = 1e-3
OUTPUTS = ("body_acc", "wheel_acc", "susp_defl", "body_vel", "wheel_vel", "defl_vel",
           "damper_force")


def simulate(core: EcuCore | None, damper_mode: int, road: np.ndarray) -> dict:
    rec = {k: np.empty(road.size) for k in (*OUTPUTS, "force_demand")}
    with fmu_plant.FmuPlant(plant_fmu.fmu_path("quarter_car")) as plant:
        plant.initialize(0.0, {"damper_mode": damper_mode})
        write = plant.real_writer(["zr", "current", "c_cmd"])
        read = plant.real_reader(list(OUTPUTS))
        current, c_cmd, demand = 0.0, SuspensionParams().c_passive, 0.0
        for k in range(road.size):
            write((road[k], current, c_cmd))  # the command of the previous tick
            y = dict(zip(OUTPUTS, read(), strict=True))
            for name in OUTPUTS:
                rec[name][k] = y[name]
            rec["force_demand"][k] = demand  # the demand being applied now
            if core is not None:
                cmd = core.step(y, DT)
                current, c_cmd, demand = cmd.current, cmd.c_demand, cmd.force_demand
            if k < road.size - 1:
                plant.do_step(k * DT, DT)
    return rec


@pytest.fixture(scope="module")
def runs():
    t, road = class_c_road(15.0, 10.0, seed=3)
    # the car stands still for the ECU's 1 s zero-g calibration first, as on the bench
    still = int(round(1.0 / DT))
    road = np.concatenate([np.zeros(still), road])
    t = (np.arange(road.size) - still) * DT
    p = SuspensionParams()
    inverse = MRInverseModel.from_file()

    def core(law: str) -> EcuCore:
        return EcuCore(make_law(law, p), make_estimator("complementary"), inverse, p)

    return t, {
        "passive": simulate(None, 0, road),
        "ideal": simulate(core("mixed"), 1, road),
        "mr": simulate(core("mixed"), 2, road),
    }


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2)))


def test_mr_damper_tracks_the_demanded_force(runs):
    t, r = runs
    settled = t > 3.0
    mr = r["mr"]
    corr = np.corrcoef(mr["damper_force"][settled], mr["force_demand"][settled])[0, 1]
    assert corr > 0.9
    err = mr["damper_force"][settled] - mr["force_demand"][settled]
    assert rms(err) < 0.45 * rms(mr["force_demand"][settled])
    # the ideal damper follows its c_demand exactly (up to estimation of defl_vel)
    ideal = r["ideal"]
    assert np.corrcoef(ideal["damper_force"][settled], ideal["force_demand"][settled])[0, 1] > 0.98


def test_mixed_control_reduces_body_acceleration(runs):
    """The paper: -9.78 % (ideal damper, simulation), -5.93 % (MR damper, HIL)."""
    t, r = runs
    settled = t > 3.0
    passive = rms(r["passive"]["body_acc"][settled])
    ideal = rms(r["ideal"]["body_acc"][settled]) / passive - 1.0
    mr = rms(r["mr"]["body_acc"][settled]) / passive - 1.0
    assert -0.16 < ideal < -0.06
    assert -0.10 < mr < -0.02
    assert ideal < mr  # the MR damper cannot follow every demand
