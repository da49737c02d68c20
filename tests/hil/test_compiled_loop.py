"""The compiled offline loop (hil/loop/c/closed_loop.c) records the Python loop's rows bit
for bit: the mixed law on an MR damper over a class C road, other laws, plain floats, an
ideal damper, the passive baseline, saturated frames (the same counts), a plant that
fails mid-run (the same rows before it, the same stop); where it cannot run, the Python loop
does and the run says why."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hil.config import RunConfig
from hil.ecu_link.offline_ecu import build_offline_core, offline_link
from hil.loop.offline import run_plant_offline
from hil.run import plan_run, run_baseline

sys.path.insert(0, str(Path(__file__).parent / "fmus"))
import builders  # noqa: E402


def offline(tmp_path, loop: str, **options):
    """One offline run as hil-run makes it, the loop chosen; its result and its link."""
    config = RunConfig(offline=True, offline_loop=loop, compare=None, plots=False,
                       **{"duration": 3.0, **options})
    plan = replace(plan_run(config), folder=tmp_path / loop)
    core = build_offline_core(config, plan.fmu_params)
    links = []

    def make_link(plant):
        links.append(offline_link(config, core, plan.h))
        return links[0]

    return run_plant_offline(plan, make_link, core.needs), links[0]


def assert_same_rows(a: dict, b: dict) -> None:
    """The same doubles, bit for bit (0.0 and -0.0 told apart)."""
    names = [n for n in a if not n.startswith("_")]
    assert names and a["t"].size > 0
    differ = [n for n in names if a[n].shape != b[n].shape
              or not np.array_equal(a[n].view(np.uint64), b[n].view(np.uint64))]
    assert differ == [], f"channels differ: {differ}"


CASES = {
    "mixed-mr-class-C": {"road": "iso8608", "road_options": {"road_class": "C"}},
    "sh-add-bump-plain-floats": {"road": "bump", "controller": "sh-add",
                                 "frame_scaling": False},
    "skyhook-continuous-ideal-damper": {"road": "iso8608", "damper": "ideal",
                                        "controller": "skyhook",
                                        "law_options": {"mode": "continuous"}},
    "wc-sine": {"road": "sine", "controller": "wc"},
    "mixed-mr-fmi3": {"road": "iso8608", "fmi_version": 3},
    "mixed-typical-sensors": {"road": "iso8608", "sensor_model": "typical"},
    "sh-add-worst-sensors-bump": {"road": "bump", "controller": "sh-add",
                                  "sensor_model": "worst"},
    "skyhook-ideal-sensors": {"road": "iso8608", "controller": "skyhook", "sensors": "ideal"},
    "mixed-ideal-sensors-typical-model": {"road": "bump", "sensors": "ideal",
                                          "sensor_model": "typical"},
    # the ECU's timing of docs/hil-error.md: a compute delay, an own period, both
    "mixed-ecu-delay": {"road": "iso8608", "ecu_compute_delay_s": 1.5e-3},
    "mixed-ecu-period": {"road": "iso8608", "ecu_period_s": 2e-3},
    "sh-add-ecu-period-and-delay-typical": {"road": "bump", "controller": "sh-add",
                                            "ecu_period_s": 2e-3, "ecu_compute_delay_s": 1.5e-3,
                                            "sensor_model": "typical"},
    "mixed-ecu-period-shorter-than-a-tick": {"road": "bump", "ecu_period_s": 0.4e-3},
}


@pytest.mark.parametrize("options", CASES.values(), ids=CASES.keys())
def test_the_compiled_loop_records_the_python_rows_bit_for_bit(tmp_path, options):
    ref, _ = offline(tmp_path, "python", **options)
    got, _ = offline(tmp_path, "auto", **options)
    assert ref["_loop"] == "python (asked for)" and got["_loop"] == "compiled"
    assert ref["_stop"] is None and got["_stop"] is None
    assert_same_rows(ref, got)
    assert np.ptp(got["current" if options.get("damper") != "ideal" else "c_demand"]) > 0


#: Every effect of a sensor at once: a random walk of the bias, dropouts of both kinds (one
#: that ends, one that does not), a range the bump exceeds, a converter without steps.
SENSOR_FILE = """
base = "typical"
seed = 7
[body_acc]
bias_walk = 0.002
dropout = { at_s = 0.8, for_s = 0.3, mode = "stuck" }
[wheel_acc]
range = 10.0
jitter_s = 0.0002
[susp_defl]
resolution = 0.0
dropout = { at_s = 1.5, mode = "zero" }
"""


def test_every_sensor_effect_reads_the_same_compiled(tmp_path):
    path = tmp_path / "sensors.toml"
    path.write_text(SENSOR_FILE)
    options = {"road": "bump", "sensor_model": str(path)}
    ref, _ = offline(tmp_path, "python", **options)
    got, _ = offline(tmp_path, "auto", **options)
    assert got["_loop"] == "compiled"
    assert_same_rows(ref, got)
    meas = got["wheel_acc_meas"]
    assert 10.0 < np.max(np.abs(meas)) < 10.1  # held at its range (then rounded to its step)
    assert np.sum(np.abs(meas) > 10.0) > 5
    assert got["_sensors"] == ref["_sensors"]
    # each held reading is recorded one step above the range (so are the few just below it)
    assert 0 < got["_sensors"]["saturated"]["wheel_acc"] <= np.sum(np.abs(meas) > 10.0)
    assert np.all(got["susp_defl_meas"][got["t"] >= 1.5] == 0.0)
    stuck = (got["t"] > 0.8) & (got["t"] < 1.1)
    assert np.ptp(got["body_acc_meas"][stuck]) == 0.0


def test_the_passive_baseline_runs_compiled_and_equal(tmp_path):
    config = RunConfig(offline=True, road="bump", duration=2.0)
    plan = plan_run(config)
    ref = run_baseline(replace(plan, folder=tmp_path / "a",
                               config=replace(config, offline_loop="python")))
    got = run_baseline(replace(plan, folder=tmp_path / "b"))
    assert got["_loop"] == "compiled"
    assert_same_rows(ref, got)


#: Noisy sensors without a range of their own: each reading draws a deviate for the random
#: walk, the noise and the jitter, so 3 s draw 9000 ahead (more than two 4096-deviate
#: blocks), most of them unread when the ECU refuses a sample at the bump.
NOISY = """
[body_acc]
noise_density = 0.01
bias_walk = 0.001
jitter_s = 1e-5
"""


@pytest.mark.parametrize("sensors,model", [("estimated", None), ("ideal", None),
                                           ("estimated", NOISY)], ids=["est", "ideal", "noisy"])
def test_saturated_frames_are_counted_as_the_python_loop_counts_them(tmp_path, sensors,
                                                                    model):
    # a 0.8 m bump at 30 m/s: deflection and both accelerations leave the Sensors frame's
    # range (+-0.328 m, +-65.5 and +-655 m/s2), the wheel's and the deflection's velocity
    # SensorsTrueVel's (+-6.55 m/s); noisy sensors: the Python ticks that take over go on
    # with the deviates the compiled sensors drew ahead, as one Python run would
    options = {"road": "bump", "road_options": {"height": 0.8}, "speed": 30.0,
               "sensors": sensors}
    if model is not None:
        (tmp_path / "noisy.toml").write_text(model)
        options["sensor_model"] = str(tmp_path / "noisy.toml")
    ref, ref_link = offline(tmp_path, "python", **options)
    got, got_link = offline(tmp_path, "auto", **options)
    # a saturated value is beyond the range the ECU accepts too: C counts the sample it
    # saturates, and the Python ticks take over there (the ECU refuses it)
    assert got["_loop"].startswith("python (from tick ") and "compiled before" in got["_loop"]
    assert_same_rows(ref, got)
    assert got_link.refusals.to_json() == ref_link.refusals.to_json() is not None
    counts = ref_link.scaling.codec.saturated
    expected = {"Sensors.body_acc", "Sensors.wheel_acc", "Sensors.susp_defl"}
    if sensors == "ideal":
        expected |= {"SensorsTrueVel.wheel_vel", "SensorsTrueVel.defl_vel"}
    assert set(counts) == expected
    assert got_link.scaling.codec.saturated == counts


@pytest.mark.parametrize("fmi", [2, 3])
def test_a_plant_that_fails_mid_run_stops_both_loops_alike(tmp_path, fmi):
    # the plant's RK4 at 50 ms steps on a 20 Hz run: its states run away and doStep
    # returns Error a few ticks in (what the FMU logged is in the reason)
    options = {"road": "bump", "rate_hz": 20.0, "set_values": {"h_int": 0.05},
               "duration": 10.0, "fmi_version": fmi}
    ref, _ = offline(tmp_path, "python", **options)
    got, _ = offline(tmp_path, "auto", **options)
    assert got["_loop"] == "compiled"
    assert ref["_stop"] is not None and ref["_stop"]["by"] == "plant"
    assert got["_stop"] == ref["_stop"]
    assert f"fmi{fmi}DoStep returned Error" in got["_stop"]["reason"]
    assert "non-finite" in got["_stop"]["reason"]  # the FMU's own log line
    assert 0 < got["t"].size < 200
    assert_same_rows(ref, got)


@pytest.fixture(scope="module")
def third_party(tmp_path_factory):
    """A third party's car (PythonFMU), its variables in its own names and units."""
    pytest.importorskip("pythonfmu")
    from test_third_party import MAPPING

    folder = tmp_path_factory.mktemp("tp")
    (folder / "map.toml").write_text(MAPPING)
    return builders.build_pythonfmu("ThirdPartyCar.py", folder), folder / "map.toml"


@pytest.mark.parametrize("fail", [None, 1, 2], ids=["runs", "goes-nan", "discards"])
def test_a_mapped_third_party_plant_runs_compiled_and_equal(tmp_path, third_party, fail):
    # the mapping converts mm and flips a sign; the car takes only zr; FailMode 1 makes its
    # body_acc NaN at 0.5 s, 2 its doStep return Discard
    fmu, mapping = third_party
    options = {"road": "bump", "fmu": fmu, "mapping": mapping, "damper": "passive",
               "controller": "passive", "duration": 1.0,
               "set_values": {"FailMode": fail, "FailAt": 0.5} if fail else {}}
    ref, _ = offline(tmp_path, "python", **options)
    got, _ = offline(tmp_path, "auto", **options)
    assert got["_loop"] == "compiled"
    assert got["_stop"] == ref["_stop"]
    assert (got["_stop"] is None) == (fail is None)
    assert_same_rows(ref, got)
    assert np.all(np.isnan(got["body_pos"]))  # a role the mapping leaves out: NaN


def test_a_plant_without_zr_rate_holds_the_road_over_the_step_compiled(tmp_path):
    mapping = tmp_path / "held.toml"
    mapping.write_text('[inputs]\nzr_rate = ""\n[outputs]\ntire_load = ""\n')
    options = {"road": "bump", "mapping": mapping}
    ref, _ = offline(tmp_path, "python", **options)
    got, _ = offline(tmp_path, "auto", **options)
    assert got["_loop"] == "compiled"
    assert_same_rows(ref, got)
    assert np.all(np.isnan(got["tire_load"]))


@pytest.mark.parametrize("options,why", [
    ({"ecu_compute_delay_s": 0.015, "ecu_period_s": 0.0002}, "compute delay holds more"),
])
def test_where_it_cannot_run_the_python_loop_does_and_says_why(tmp_path, options, why):
    got, _ = offline(tmp_path, "auto", road="bump", duration=0.5, **options)
    assert got["_loop"].startswith("python (") and why in got["_loop"]
    assert got["_stop"] is None and got["t"].size == 500
