"""Plants made of several FMUs (fixed-step Gauss-Seidel / Jacobi master) and Model Exchange
FMUs integrated by the bench (RK4), against the monolithic built-in plant."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

import plant_fmu
from hil.check import check_fmu
from hil.config import RunConfig
from hil.ecu_link.command import ActuatorCommand
from hil.ecu_link.in_process import ConstantLink
from hil.errors import ConfigError
from hil.loop.offline import run_plant_offline
from hil.loop.plan import RunPlan
from hil.plant.factory import open_plant
from hil.plant.model_exchange import MePlant
from hil.plant.system import SystemPlant
from hil.record.channels import load_channels
from hil.record.metrics import summarize
from hil.road import make_road
from hil.run import execute

sys.path.insert(0, str(Path(__file__).parent / "fmus"))
import builders  # noqa: E402

METRICS = ("body_acc_rms", "body_acc_peak", "tire_load_rms", "sws_rms")
H, N = 1e-3, 5000
ROAD = make_road("bump", speed=10.0, duration=None, seed=0)

THIRD_PARTY_SYSTEM = """
[system]
algorithm = "{algorithm}"
order = ["car", "damper"]
connections = [
  "car.DeflectionMM -> damper.defl",          # mm -> m from the declared units
  "car.DeflectionRate -> damper.defl_vel",
  "damper.damper_force -> car.DamperForceIn",
]
[fmus.car]
path = "{car}"
parameters = {{ DampingRate = 0.0 }}
[fmus.damper]
path = "builtin:mr_damper_rig"
[inputs]
zr = "car.RoadHeight"
current = "damper.current"
[outputs]
body_acc = "car.BodyAcceleration"
wheel_acc = "car.WheelAcceleration"
susp_defl = "car.DeflectionMM"
tire_load = "car.TireCompressionForce"
damper_force = "damper.damper_force"
"""
SYSTEM_MAPPING = '[outputs]\ntire_load = { name = "tire_load", scale = -1.0 }\n'

SPLIT_BUILTIN = """
[system]
connections = ["car.susp_defl -> damper.defl", "car.defl_vel -> damper.defl_vel",
               "damper.damper_force -> car.ext_damper_force"]
[fmus.car]
path = "builtin:quarter_car"
fmi = {fmi}
parameters = {{ damper_mode = 3 }}
[fmus.damper]
path = "builtin:mr_damper_rig"
fmi = {fmi}
[inputs]
zr = "car.zr"
zr_rate = "car.zr_rate"
current = "damper.current"
[outputs]
body_acc = "car.body_acc"
wheel_acc = "car.wheel_acc"
susp_defl = "car.susp_defl"
body_vel = "car.body_vel"
wheel_vel = "car.wheel_vel"
defl_vel = "car.defl_vel"
tire_load = "car.tire_load"
damper_force = "damper.damper_force"
"""


def _plan(fmu, folder, start_values, mapping=None) -> RunPlan:
    return RunPlan(RunConfig(mapping=mapping), Path(fmu), ROAD, H, N, Path(folder),
                   start_values)


def _offline(plant, folder, start_values, current, mapping=None):
    data = run_plant_offline(_plan(plant, folder, start_values, mapping),
                             lambda _p: ConstantLink(ActuatorCommand(current, 0.0)))
    assert data["_stop"] is None, data["_stop"]
    return data


@pytest.fixture(scope="module")
def monolithic_mr(tmp_path_factory):
    d = tmp_path_factory.mktemp("mono")
    return _offline(plant_fmu.fmu_path("quarter_car", 2), d, {"damper_mode": 2}, 1.0)


@pytest.fixture(scope="module")
def car_with_units(tmp_path_factory):
    pytest.importorskip("pythonfmu")
    d = tmp_path_factory.mktemp("car")
    fmu = builders.build_pythonfmu("ThirdPartyCar.py", d)
    return builders.declare_units(fmu, d / "car_units.fmu", {"DeflectionMM": ("mm", 1e-3, "m")})


def _system(tmp_path, algorithm, car):
    path = tmp_path / f"system_{algorithm}.toml"
    path.write_text(THIRD_PARTY_SYSTEM.format(algorithm=algorithm, car=car))
    mapping = tmp_path / "map.toml"
    mapping.write_text(SYSTEM_MAPPING)
    return path, mapping


def _errors(a, b):
    return {k: abs(b[k] - a[k]) / abs(a[k]) for k in METRICS}


def test_third_party_car_plus_our_mr_damper_matches_monolithic(tmp_path, monolithic_mr,
                                                               car_with_units):
    ref = summarize(monolithic_mr)
    errs = {}
    for algorithm in ("gauss-seidel", "jacobi"):
        path, mapping = _system(tmp_path, algorithm, car_with_units)
        data = _offline(path, tmp_path / algorithm, {}, 1.0, mapping)
        errs[algorithm] = _errors(ref, summarize(data))
        assert max(errs[algorithm].values()) < 0.02, (algorithm, errs[algorithm])
        # the damper FMU's force, exposed by the system, follows the monolithic one
        peak = np.max(np.abs(monolithic_mr["damper_force"]))
        assert np.max(np.abs(data["damper_force"] - monolithic_mr["damper_force"])) < 0.05 * peak
    # Gauss-Seidel feeds the damper the car's state at t + h: closer than Jacobi
    assert sum(errs["gauss-seidel"].values()) < sum(errs["jacobi"].values())


def test_system_exposes_qualified_variables_and_converts_units(tmp_path, car_with_units):
    path, _ = _system(tmp_path, "gauss-seidel", car_with_units)
    with SystemPlant(path) as plant:
        assert plant.connections[0].scale == pytest.approx(1e-3)  # mm -> m
        assert {"zr", "current", "body_acc", "car.SprungMass", "damper.I_max"} \
            <= set(plant.variables)
        assert plant.variables["current"].causality == "input"
        plant.initialize(0.0, {"damper.I_max": 3.0, "car.SprungMass": 300.0})
        assert plant.get(["car.SprungMass", "damper.I_max"]) == {"car.SprungMass": 300.0,
                                                                 "damper.I_max": 3.0}


@pytest.mark.parametrize("fmi", [2, 3])
def test_split_builtin_car_and_damper_match_monolithic(tmp_path, monolithic_mr, fmi):
    path = tmp_path / "split.toml"
    path.write_text(SPLIT_BUILTIN.format(fmi=fmi))
    data = _offline(path, tmp_path / "split", {}, 1.0)
    errs = _errors(summarize(monolithic_mr), summarize(data))
    assert max(errs.values()) < 0.02, errs


def test_split_plant_runs_the_mr_controller_like_the_monolithic_plant(tmp_path):
    path = tmp_path / "split.toml"
    path.write_text(SPLIT_BUILTIN.format(fmi=2))
    common = dict(offline=True, damper="mr", controller="skyhook", sensors="ideal",
                  compare=None, plots=False, quiet=True)
    mono = execute(RunConfig(out=tmp_path / "mono", **common), say=lambda _: None)
    split = execute(RunConfig(out=tmp_path / "sys", fmu=path, **common), say=lambda _: None)
    assert split["status"] == "completed", split.get("stop_reason")
    assert split["offline"]["loop"].startswith("python (the plant is a SystemPlant")
    errs = _errors(mono["metrics"], split["metrics"])
    assert max(errs.values()) < 0.02, errs


def test_nan_inside_the_system_stops_the_run_naming_the_connection(tmp_path, car_with_units):
    path, mapping = _system(tmp_path, "gauss-seidel", car_with_units)
    data = run_plant_offline(_plan(path, tmp_path / "nan", {"car.FailMode": 1, "car.FailAt": 1.0},
                                   mapping),
                             lambda _p: ConstantLink(ActuatorCommand(1.0, 0.0)))
    assert "car.DeflectionMM -> damper.defl" in data["_stop"]["reason"]
    assert data["t"].size == 999 and np.all(np.isfinite(data["body_acc"]))


@pytest.mark.parametrize("edit, message", [
    (lambda s: s.replace('"car.DeflectionRate -> damper.defl_vel"',
                         '"car.DeflectionRate -> dumper.defl_vel"'), "no FMU named 'dumper'"),
    (lambda s: s.replace('"car.DeflectionRate -> damper.defl_vel"',
                         '"car.DeflectionRate -> damper.defl"'), "connected twice"),
    (lambda s: s.replace('"car.DeflectionRate -> damper.defl_vel"',
                         '"car.DeflectionRate -> damper.defl_velo"'), "did you mean defl_vel"),
    (lambda s: s.replace('algorithm = "gauss-seidel"', 'algorithm = "newton"'),
     "not one of gauss-seidel, jacobi"),
])
def test_system_file_errors_are_one_line(tmp_path, car_with_units, edit, message):
    path, _ = _system(tmp_path, "gauss-seidel", car_with_units)
    path.write_text(edit(path.read_text()))
    with pytest.raises(ConfigError) as err:
        SystemPlant(path)
    assert message in str(err.value) and "\n" not in str(err.value)
    assert str(path) in str(err.value)


@pytest.fixture(scope="module")
def me_fmu(tmp_path_factory):
    return builders.build_me_quarter_car(tmp_path_factory.mktemp("me"))


def test_model_exchange_plant_matches_builtin_passive(tmp_path, me_fmu):
    held = tmp_path / "held.toml"  # the ME plant has no zr_rate: the road held, like it
    held.write_text('[inputs]\nzr_rate = ""\n')
    ref = _offline(plant_fmu.fmu_path("quarter_car", 2), tmp_path / "ref",
                   {"damper_mode": 0}, 0.0, held)
    plant, binding = open_plant(me_fmu)
    assert isinstance(plant, MePlant)
    plant.close()
    data = _offline(me_fmu, tmp_path / "me", {}, 0.0)
    assert data["_loop"].startswith("python (the plant is a MePlant")
    errs = _errors(summarize(ref), summarize(data))
    assert max(errs.values()) < 0.01, errs
    # same solver (RK4, 0.1 ms) on the same equations: the time series agree closely
    assert np.max(np.abs(data["body_acc"] - ref["body_acc"])) < 1e-3 * np.max(
        np.abs(ref["body_acc"]))


def test_model_exchange_events_are_detected(me_fmu):
    thr = 0.004
    with MePlant(me_fmu) as plant:
        plant.initialize(0.0, {"defl_threshold": thr})
        write, read = plant.real_writer(["zr"]), plant.real_reader(["susp_defl"])
        defl = []
        for k in range(2000):
            write([ROAD.height(k * H)])
            plant.do_step(k * H, H)
            defl.append(read()[0])
        crossings = plant._fmu.getInteger([0])[0]
    expected = int(np.sum(np.diff(np.asarray(defl) > thr) != 0))
    assert expected >= 2
    assert crossings == expected


def test_model_exchange_fmu_that_rejects_a_step_stops_the_run_cleanly(tmp_path, me_fmu):
    out = tmp_path / "run"
    s = execute(RunConfig(offline=True, fmu=me_fmu, damper="passive", controller="passive",
                          compare=None, plots=False, quiet=True, out=out,
                          set_values={"fail_at": 1.0}), say=lambda _: None)
    assert s["status"] == "stopped"
    assert "returned Error" in s["stop_reason"]
    ch = load_channels(out)
    # the step from 0.999 s reaches t = 1 s inside its RK4 stages: it is the one rejected
    assert ch["t"].size == s["ticks_recorded"] == 999 and ch["t"][-1] == pytest.approx(0.999)
    assert json.loads((out / "summary.json").read_text())["stop_reason"] == s["stop_reason"]


def test_all_wiring_errors_of_a_system_come_at_once(tmp_path, car_with_units):
    path, _ = _system(tmp_path, "gauss-seidel", car_with_units)
    path.write_text(path.read_text()
                    .replace('"car.DeflectionRate -> damper.defl_vel"',
                             '"car.DeflectionRate -> damper.defl_velo"')
                    .replace('"damper.damper_force -> car.DamperForceIn"',
                             '"damper.damper_forc -> car.DamperForceIn"'))
    with pytest.raises(ConfigError) as err:
        SystemPlant(path)
    text = str(err.value)
    assert "2 wiring error(s)" in text and "defl_velo" in text and "damper_forc" in text
    assert "\n" not in text


def test_a_builtin_car_left_passive_inside_a_system_is_warned_about(tmp_path):
    path = tmp_path / "split.toml"
    path.write_text(SPLIT_BUILTIN.format(fmi=2).replace("damper_mode = 3", "damper_mode = 0"))
    warnings = [p.message for p in check_fmu(path, controller="mixed", damper="mr")
                if p.severity == "warning"]
    assert any("runs damper_mode 0" in w and "'car'" in w for w in warnings), warnings
    out = tmp_path / "run"
    s = execute(RunConfig(offline=True, fmu=path, compare=None, plots=False, quiet=True,
                          out=out, duration=0.2), say=lambda _: None)
    assert any("runs damper_mode 0" in w for w in s["warnings"])
