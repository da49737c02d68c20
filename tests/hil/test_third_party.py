"""A third-party plant FMU (built with PythonFMU, another toolchain) swapped in by a mapping
file: same passive bump metrics as the built-in plant, unit and sign conversion, clear
errors, and clean stops when the FMU returns NaN or ends the simulation itself."""

import json
import sys
from pathlib import Path

import can
import numpy as np
import pytest

from can_protocol import BENCH_STATES, FrameCodec
from hil.config import RunConfig
from hil.errors import ConfigError
from hil.plant.binding import Binding, VarBinding
from hil.plant.factory import open_plant, start_values_for
from hil.plant.mapping import load_binding
from hil.plant.roles import missing_roles, require_roles
from hil.record.channels import load_channels
from hil.run import execute
from hil.units import factor

sys.path.insert(0, str(Path(__file__).parent / "fmus"))
import builders  # noqa: E402

pytest.importorskip("pythonfmu")

MAPPING = """
[inputs]
zr = "RoadHeight"

[outputs]
body_acc = "BodyAcceleration"
wheel_acc = "WheelAcceleration"
susp_defl = { name = "DeflectionMM", unit = "mm" }
body_vel = "BodySpeed"
wheel_vel = "WheelSpeed"
defl_vel = "DeflectionRate"
tire_load = { name = "TireCompressionForce", scale = -1.0 }
damper_force = "DamperForce"

[parameters]
DampingRate = 1600.0
"""
METRICS = ("body_acc_rms", "body_acc_peak", "tire_load_rms", "sws_rms")


@pytest.fixture(scope="module")
def tp_fmu(tmp_path_factory):
    return builders.build_pythonfmu("ThirdPartyCar.py", tmp_path_factory.mktemp("tp"))


@pytest.fixture(scope="module")
def mapping(tmp_path_factory):
    path = tmp_path_factory.mktemp("map") / "third_party.toml"
    path.write_text(MAPPING)
    return path


def _run(out, **kw):
    kw = {"damper": "passive", "controller": "passive", **kw}
    cfg = RunConfig(offline=True, compare=None, plots=False, quiet=True, out=out, **kw)
    return execute(cfg, say=lambda _: None)


#: The built-in plant with the road held over each step, like a plant without ``zr_rate``.
ROAD_HELD = '[inputs]\nzr_rate = ""\n'


@pytest.fixture(scope="module")
def builtin_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("builtin")
    held = folder / "held.toml"
    held.write_text(ROAD_HELD)
    return _run(folder / "run", mapping=held), load_channels(folder / "run")


def test_units_table():
    assert factor("mm", "m") == pytest.approx(1e-3)
    assert factor("km/h", "m/s") == pytest.approx(1 / 3.6)
    assert factor("g", "m/s2") == pytest.approx(9.80665)
    assert factor("kN.s/m", "Ns/m") == pytest.approx(1e3)
    assert factor("mA", "A") == pytest.approx(1e-3)
    with pytest.raises(ConfigError, match=r"'x' is in mm \(a length\).*m/s2"):
        factor("mm", "m/s2", what="x")


def test_pythonfmu_plant_reproduces_builtin_passive_bump(tp_fmu, mapping, builtin_run,
                                                         tmp_path):
    base, base_ch = builtin_run
    s = _run(tmp_path / "tp", fmu=tp_fmu, mapping=mapping)
    assert s["status"] == "completed", s.get("stop_reason")
    assert s["ticks_recorded"] == base["ticks_recorded"] == 5000
    for key in METRICS:
        assert s["metrics"][key] == pytest.approx(base["metrics"][key], rel=0.01), key
    # mm -> m and the sign of the tyre force were converted sample by sample
    ch = load_channels(tmp_path / "tp")
    for name in ("susp_defl", "tire_load", "body_acc"):
        scale = np.max(np.abs(base_ch[name]))
        assert np.max(np.abs(ch[name] - base_ch[name])) < 0.01 * scale, name


def test_mapping_binding_converts_units_and_sign(tp_fmu, mapping):
    plant, binding = open_plant(tp_fmu, mapping)
    with plant:
        assert binding.outputs["susp_defl"] == VarBinding("DeflectionMM", 1e-3, 0.0)
        assert binding.outputs["tire_load"].scale == -1.0
        assert binding.inputs == {"zr": VarBinding("RoadHeight")}
        assert binding.parameters == {"DampingRate": 1600.0}


def test_declared_unit_is_used_when_the_mapping_gives_none(tp_fmu, tmp_path):
    fmu = builders.declare_units(tp_fmu, tmp_path / "units.fmu",
                                 {"DeflectionMM": ("mm", 1e-3, "m")})
    m = tmp_path / "m.toml"
    m.write_text('[outputs]\nsusp_defl = "DeflectionMM"\nbody_acc = "BodyAcceleration"\n'
                 'wheel_acc = "WheelAcceleration"\n')
    plant, binding = open_plant(fmu, m)
    with plant:
        assert binding.outputs["susp_defl"].scale == pytest.approx(1e-3)


def test_incompatible_unit_is_one_line_naming_both_units(tp_fmu, tmp_path):
    fmu = builders.declare_units(tp_fmu, tmp_path / "units.fmu",
                                 {"BodyAcceleration": ("m/s2", 1.0, "m/s2")})
    m = tmp_path / "m.toml"
    m.write_text('[outputs]\nsusp_defl = "BodyAcceleration"\n')
    plant, _ = open_plant(fmu)
    with plant, pytest.raises(ConfigError) as err:
        load_binding(m, plant.variables, {})
    msg = str(err.value)
    assert "\n" not in msg
    assert "'BodyAcceleration'" in msg and "m/s2" in msg and "role susp_defl needs m" in msg


def test_without_mapping_the_unbound_roles_are_listed(tp_fmu):
    plant, binding = open_plant(tp_fmu)
    with plant:
        assert binding.inputs == {} and binding.outputs == {}
        assert len(binding.notes) == 1
        assert "zr" in binding.notes[0] and "body_acc" in binding.notes[0]
        with pytest.raises(ConfigError, match="the bench needs body_acc"):
            require_roles(binding)


def test_controller_needs_are_named():
    b = Binding(outputs={r: VarBinding(r) for r in ("body_acc", "susp_defl")})
    lines = missing_roles(b, "mixed", "estimated")
    assert lines == ["mixed with estimated sensors needs wheel_acc; the mapping binds none"]
    full = Binding(inputs={"zr": VarBinding("zr")},
                   outputs={r: VarBinding(r) for r in ("body_acc", "wheel_acc", "susp_defl")})
    assert missing_roles(full, "mixed", "estimated") == []
    ideal = missing_roles(full, "skyhook", "ideal", damper="mr")
    assert any("needs body_vel" in m for m in ideal)
    assert any("input current" in m for m in ideal)


def test_damper_mode_is_dropped_only_when_the_plant_lacks_it(tp_fmu):
    plant, _ = open_plant(tp_fmu)
    with plant:
        notes = []
        values = start_values_for(plant, {"damper_mode": 0, "FailMode": 0}, notes)
        assert values == {"FailMode": 0} and "damper_mode" in notes[0]


@pytest.mark.parametrize("mode, reason", [(1, "output 'body_acc' became nan at t = 2 s"),
                                          (2, "fmi2DoStep returned Discard")])
def test_fmu_failure_mid_run_stops_cleanly_and_keeps_the_records(tp_fmu, mapping, tmp_path,
                                                                 mode, reason):
    out = tmp_path / "fail"
    s = _run(out, fmu=tp_fmu, mapping=mapping, set_values={"FailMode": mode, "FailAt": 2.0})
    assert s["status"] == "stopped"
    assert reason in s["stop_reason"]
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["status"] == "stopped" and on_disk["stop_reason"] == s["stop_reason"]
    ch = load_channels(out)
    # every tick up to the failing one was recorded, the failing one was not
    assert s["ticks_recorded"] == ch["t"].size == 1999
    assert ch["t"][-1] == pytest.approx(1.999)
    assert np.all(np.isfinite(ch["body_acc"]))


def test_run_refuses_to_start_when_the_controller_lacks_a_signal(tp_fmu, tmp_path):
    m = tmp_path / "m.toml"
    m.write_text(MAPPING.replace('wheel_acc = "WheelAcceleration"\n', 'wheel_acc = ""\n'))
    with pytest.raises(ConfigError) as err:
        _run(tmp_path / "run", fmu=tp_fmu, mapping=m, controller="mixed")
    assert "mixed with estimated sensors needs wheel_acc; the mapping binds none" in str(err.value)
    assert not (tmp_path / "run").exists()  # refused before anything was created
    with pytest.raises(ConfigError, match="the mr damper is driven through the input current"):
        _run(tmp_path / "run", fmu=tp_fmu, mapping=tmp_path / "m.toml", damper="mr")


@pytest.mark.parametrize("text, message", [
    ('[outputs]\nbody_accel = "A"\n', "no role 'body_accel'; did you mean 'body_acc'?"),
    ('[outputs]\nbody_acc = { nam = "A" }\n', 'give "variable" or { name = "variable"'),
    ('[outputs]\nbody_acc = { name = "A", gain = 2 }\n', "unknown key(s) gain"),
    ('[outputs]\nbody_acc = { name = "A", scale = 0 }\n', "scale must not be 0"),
    ("[output]\n", "unknown section(s) output"),
    ('[outputs]\nbody_acc = "A\n', "is not valid TOML"),
    ('[inputs]\ndamper_force = "F"\n', "wire the FMU's force input to the MR damper FMU"),
])
def test_malformed_mapping_files_are_one_line_errors(tp_fmu, tmp_path, text, message):
    m = tmp_path / "bad.toml"
    m.write_text(text)
    with pytest.raises(ConfigError) as err:
        plant, _ = open_plant(tp_fmu, m)
        plant.close()
    assert message in str(err.value) and "\n" not in str(err.value)
    assert "bad.toml" in str(err.value)


@pytest.mark.realtime
def test_a_realtime_run_the_plant_stops_ends_with_an_error_heartbeat(tp_fmu, mapping, tmp_path):
    out = tmp_path / "rt_fail"
    cfg = RunConfig(offline=False, compare=None, plots=False, quiet=True, out=out,
                    damper="passive", controller="passive", fmu=tp_fmu, mapping=mapping,
                    duration=1.5, set_values={"FailMode": 2, "FailAt": 1.0})
    s = execute(cfg, say=lambda _: None)
    assert s["status"] == "stopped" and "Discard" in s["stop_reason"]
    codec = FrameCodec()
    heartbeats = [codec.decode_payload("BenchStatus", bytes(m.data))
                  for m in can.LogReader(out / "candump.log")
                  if m.arbitration_id == codec.frame_id("BenchStatus") and not m.is_rx]
    assert BENCH_STATES["running"] in {h["bench_state"] for h in heartbeats}
    assert heartbeats[-1]["bench_state"] == BENCH_STATES["error"]
    assert heartbeats[-1]["sim_time"] == pytest.approx(1.0, abs=0.002)
