"""Units in every input file (road CSV, sensor model, mapping and system files): one table
(hil/units.py), each unit converted to SI, an unknown unit refused in one line."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hil.config import RunConfig
from hil.errors import ConfigError
from hil.plant.factory import plant_parameters
from hil.plant.mapping import parameter_values, parse_mapping
from hil.plant.model_description import VariableInfo
from hil.plant.system import SystemPlant, read_system
from hil.road import make_road
from hil.run import execute
from hil.sensors import PRESETS, sensor_model
from hil.units import factor, parse_unit, quantity

REPO = Path(__file__).resolve().parents[2]
G0 = 9.80665


@pytest.mark.parametrize("unit, si, k", [
    ("mm", "m", 1e-3), ("cm", "m", 1e-2), ("km", "m", 1e3), ("µm", "m", 1e-6),
    ("ms", "s", 1e-3), ("us", "s", 1e-6), ("min", "s", 60.0),
    ("km/h", "m/s", 1 / 3.6), ("kph", "m/s", 1 / 3.6), ("mm/s", "m/s", 1e-3),
    ("m/s^2", "m/s2", 1.0), ("m/s²", "m/s2", 1.0), ("m.s-2", "m/s2", 1.0), ("m s⁻²", "m/s2", 1.0),
    ("g", "m/s2", G0), ("mg", "m/s2", G0 * 1e-3),
    ("kN.s/m", "Ns/m", 1e3), ("N s/mm", "N.s/m", 1e3), ("N·s/m", "N.s/m", 1.0),
    ("kN/m", "N/m", 1e3), ("mA", "A", 1e-3), ("kHz", "Hz", 1e3), ("1/s", "Hz", 1.0),
    ("ug/sqrt(Hz)", "m/s2/sqrt(Hz)", G0 * 1e-6), ("ug/√Hz", "(m/s2)/sqrt(Hz)", G0 * 1e-6),
    ("mg/min", "m/s2/s", G0 * 1e-3 / 60),
])
def test_the_unit_table_converts_to_si(unit, si, k):
    assert factor(unit, si) == pytest.approx(k, rel=1e-12)


@pytest.mark.parametrize("bad", ["furlong", "m/", "sqrt(Hz", "m)", "mm mm mm s^x"])
def test_an_unknown_unit_is_refused_in_one_line(bad):
    with pytest.raises(ConfigError, match="unknown unit") as exc:
        parse_unit(bad)
    assert "\n" not in str(exc.value)


def test_a_unit_of_another_quantity_is_refused():
    with pytest.raises(ConfigError, match=r"'20 s' is in s \(a time\).*m \(a length\)"):
        quantity("20 s", "m", "20 s")
    assert quantity("10 us", "s") == 1e-05  # exact, not 9.999999999999999e-06
    assert quantity(0.25, "m") == 0.25  # a bare number is already in the unit


# -- road CSV -------------------------------------------------------------------------------

def _profile() -> tuple[np.ndarray, np.ndarray]:
    """A bumpy profile: t [s] 0..2 and z [m] up to 10 mm, irregular on purpose."""
    t = np.linspace(0.0, 2.0, 201)
    z = 0.005 * (1 - np.cos(2 * np.pi * t)) * (t < 1.0) + 0.002 * np.sin(17 * t) ** 2
    return t, z


def _write(path: Path, header: str, a: np.ndarray, z: np.ndarray) -> Path:
    rows = "".join(f"{float(x)!r},{float(y)!r}\n" for x, y in zip(a, z, strict=True))
    path.write_text(header + "\n" + rows)
    return path


def test_the_same_road_in_m_and_mm_gives_the_same_heights(tmp_path):
    t, z = _profile()
    in_m = make_road("csv", csv_path=_write(tmp_path / "m.csv", "t [s],z [m]", t, z))
    in_mm = make_road("csv", csv_path=_write(tmp_path / "mm.csv", "time [ms],height (mm)",
                                             t * 1e3, z * 1e3))
    plain = make_road("csv", csv_path=_write(tmp_path / "si.csv", "t,z", t, z))
    grid = np.linspace(-0.1, 2.1, 2201)
    np.testing.assert_allclose(in_mm.height(grid), in_m.height(grid), rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(plain.height(grid), in_m.height(grid))
    assert in_mm.describe()["units"] == {"time": "ms", "height": "mm"}
    assert plain.describe()["units"] == {"time": "s", "height": "m"}


def test_a_distance_column_in_km_and_a_height_in_cm(tmp_path):
    t, z = _profile()
    speed = 10.0
    in_m = make_road("csv", speed=speed, csv_path=_write(tmp_path / "m.csv", "x [m],z [m]",
                                                         t * speed, z))
    in_km = make_road("csv", speed=speed, csv_path=_write(tmp_path / "km.csv", "x [km],z [cm]",
                                                          t * speed / 1e3, z * 1e2))
    grid = np.linspace(0.0, 2.0, 2001)
    np.testing.assert_allclose(in_km.height(grid), in_m.height(grid), rtol=1e-12, atol=1e-15)


def test_a_10_mm_bump_is_10_mm(tmp_path):
    """The case of issue 27: ``z [mm]`` was read as metres (a 10 mm bump became 10 m)."""
    road = make_road("csv", csv_path=_write(tmp_path / "bump.csv", "t [s],z [mm]",
                                            np.array([0.0, 0.25, 0.5]), np.array([0, 10.0, 0])))
    assert road.height(0.25) == pytest.approx(0.010, rel=1e-12)


def test_offline_runs_on_the_road_in_m_and_in_mm_agree(tmp_path):
    t, z = _profile()
    runs = {}
    for name, header, k in (("m", "t [s],z [m]", 1.0), ("mm", "t [ms],z [mm]", 1e3)):
        road = _write(tmp_path / f"{name}.csv", header, t * k, z * k)
        cfg = RunConfig(road="csv", road_options={"csv_path": road}, offline=True,
                        compare=None, plots=False, quiet=True, duration=1.0,
                        out=tmp_path / f"run_{name}")
        runs[name] = execute(cfg, say=lambda _: None)["metrics"]
    for key, value in runs["m"].items():
        if isinstance(value, float):
            assert runs["mm"][key] == pytest.approx(value, rel=1e-9), key
    assert 0.0 < runs["m"]["body_acc_rms"] < 5.0  # a 10 mm road, not 10 m


def _hil(args: list[str], tmp_path: Path) -> str:
    res = subprocess.run([sys.executable, "-m", "hil.cli", *args, "--out", str(tmp_path / "o")],
                         capture_output=True, text=True, timeout=120, cwd=REPO,
                         env=dict(os.environ, PYTHONPATH=str(REPO)))
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2, res.stderr[-3000:]
    assert len(lines) == 1 and lines[0].startswith("hil-run: error:"), res.stderr[-3000:]
    assert not (tmp_path / "o").exists()
    return lines[0]


@pytest.mark.parametrize("header, words", [
    ("t [s],z [furlong]", "unknown unit 'furlong'"),
    ("t [s],z [s]", "'z [s]' is in s (a time)"),
    ("t [m],z [mm]", "'t [m]' is in m (a length)"),
])
def test_a_road_csv_with_a_bad_unit_is_refused(tmp_path, header, words):
    road = tmp_path / "road.csv"
    road.write_text(f"{header}\n0,0\n1,1\n")
    line = _hil(["--road", "csv", "--road-file", str(road), "--offline"], tmp_path)
    assert "road.csv: line 1" in line and words in line


# -- sensor model files ---------------------------------------------------------------------

def test_a_sensor_file_with_units_equals_the_same_in_si(tmp_path):
    with_units = tmp_path / "units.toml"
    with_units.write_text(
        '[body_acc]\nbias = "20 mg"\nnoise_density = "150 ug/sqrt(Hz)"\n'
        'bias_drift = "0.5 mg/min"\nbias_walk = "2 ug/s/rtHz"\nbandwidth_hz = "0.28 kHz"\n'
        'resolution = "0.98 mg"\nrange = "2 g"\njitter_s = "10 us"\n'
        '[susp_defl]\nrange = "100 mm"\nresolution = "48.828125 um"\n'
        'dropout = { at_s = "2000 ms", for_s = "0.1 s", mode = "zero" }\n')
    si = tmp_path / "si.toml"
    si.write_text(
        f"[body_acc]\nbias = {20e-3 * G0!r}\nnoise_density = {150e-6 * G0!r}\n"
        f"bias_drift = {0.5e-3 * G0 / 60!r}\nbias_walk = {2e-6 * G0!r}\nbandwidth_hz = 280.0\n"
        f"resolution = {0.98e-3 * G0!r}\nrange = {2 * G0!r}\njitter_s = 1e-5\n"
        "[susp_defl]\nrange = 0.1\nresolution = 48.828125e-6\n"
        'dropout = { at_s = 2.0, for_s = 0.1, mode = "zero" }\n')
    a, b = sensor_model(str(with_units)), sensor_model(str(si))
    for name in ("body_acc", "susp_defl"):
        for effect, value in vars(b.channels[name]).items():
            got = getattr(a.channels[name], effect)
            if isinstance(value, float):
                assert got == pytest.approx(value, rel=1e-12), (name, effect)
            else:
                assert got == value, (name, effect)
    typical = PRESETS["typical"].channels["body_acc"]
    assert a.channels["body_acc"].bias == pytest.approx(typical.bias, rel=1e-12)


@pytest.mark.parametrize("line, words", [
    ('bias = "20 furlong"', "unknown unit 'furlong'"),
    ('bias = "20 mm"', "is in mm (a length)"),
    ('jitter_s = "10 mg"', "is in mg (an acceleration)"),
    ('bias = "much"', "is not a number or a number with a unit"),
])
def test_a_sensor_file_with_a_bad_unit_is_refused(tmp_path, line, words):
    path = tmp_path / "bad.toml"
    path.write_text(f"[body_acc]\n{line}\n")
    with pytest.raises(ConfigError) as exc:
        sensor_model(str(path))
    assert words in str(exc.value) and "bad.toml" in str(exc.value)
    assert "\n" not in str(exc.value)


# -- mapping and system files ---------------------------------------------------------------

def _var(name: str, unit: str | None, causality: str = "parameter") -> VariableInfo:
    return VariableInfo(name, 0, "Real", causality, "fixed", unit, "1.0", None)


def test_mapping_parameters_with_units_go_to_the_fmus_declared_unit():
    variables = {"Spring": _var("Spring", "N/mm"), "Mass": _var("Mass", "kg"),
                 "Bare": _var("Bare", None)}
    values, problems = parameter_values({"Spring": "20 kN/m", "Mass": 317.5, "Bare": "3"},
                                        variables)
    assert problems == []
    assert values == {"Spring": pytest.approx(20.0), "Mass": 317.5, "Bare": 3.0}
    _, problems = parameter_values({"Spring": "20 s", "Bare": "3 mm", "Mass": "heavy"},
                                   variables)
    text = [str(p) for p in problems]
    assert "is in s (a time)" in text[0] and "N/mm (a stiffness)" in text[0]
    assert "declares no unit" in text[1]
    assert "the value is text 'heavy'" in text[2]


def test_a_mapping_offset_with_a_unit_is_in_the_roles_unit():
    mapping = parse_mapping({"outputs": {"susp_defl": {"name": "D", "unit": "mm",
                                                       "offset": "2 mm"}}})
    assert mapping.outputs["susp_defl"].offset == pytest.approx(0.002, rel=1e-12)
    with pytest.raises(ConfigError, match="unknown unit 'parsec'"):
        parse_mapping({"outputs": {"susp_defl": {"name": "D", "offset": "2 parsec"}}})


def test_a_system_file_takes_max_step_with_a_unit(tmp_path):
    text = ('[fmus.car]\npath = "builtin:quarter_car"\nmax_step = "0.1 ms"\n'
            '[inputs]\nzr = "car.zr"\n[outputs]\nbody_acc = "car.body_acc"\n')
    (tmp_path / "s.toml").write_text(text)
    assert read_system(tmp_path / "s.toml").fmus[0].max_step == pytest.approx(1e-4, rel=1e-12)
    (tmp_path / "bad.toml").write_text(text.replace("0.1 ms", "0.1 mm"))
    with pytest.raises(ConfigError, match="max_step"):
        read_system(tmp_path / "bad.toml")


def test_a_system_files_parameters_with_units_go_to_the_fmus_units(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('[fmus.car]\npath = "builtin:quarter_car"\n'
                    'parameters = { c_passive = "1.8 kN.s/m", ms = 300.0 }\n'
                    '[inputs]\nzr = "car.zr"\n[outputs]\nbody_acc = "car.body_acc"\n')
    plant = SystemPlant(path)
    try:
        assert plant.spec.fmus[0].parameters == {"c_passive": pytest.approx(1800.0), "ms": 300.0}
    finally:
        plant.close()
    path.with_name("ok.toml").write_text(path.read_text())
    path.write_text(path.read_text().replace("1.8 kN.s/m", "1.8 kN"))
    with pytest.raises(ConfigError, match=r"\[fmus.car\] parameters: 'c_passive': '1.8 kN' is "
                                          r"in kN \(a force\)"):
        SystemPlant(path)
    with pytest.raises(ConfigError, match="'1.8 kN' is in kN"):
        plant_parameters(path, {})
    assert plant_parameters(path.with_name("ok.toml"), {})["c_passive"] == pytest.approx(1800.0)
