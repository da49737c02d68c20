"""Third-party plants that misbehave end cleanly, the ECU process gets the run's parameters,
and nothing writes into the package. Every FMU here is built by a real toolchain (PythonFMU,
gcc, or our own build with its model description edited the way an exporter may write it)."""

import hashlib
import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest

import plant_fmu
from hil.check import check_fmu
from hil.record.channels import load_channels

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).parent / "fmus"))
import builders  # noqa: E402
from test_verdicts import TP_MAPPING, hil, one_line_error, summary  # noqa: E402

PACKAGES = ("hil", "ecu", "can_protocol", "plant_fmu", "paper", "mr_rig", "rt_process",
            "native_lib")


@pytest.fixture(scope="module")
def tp_fmu(tmp_path_factory):
    return builders.build_pythonfmu("ThirdPartyCar.py", tmp_path_factory.mktemp("tp"))


def _mapping(tmp_path, text):
    path = tmp_path / "map.toml"
    path.write_text(text)
    return path


def _errors(problems):
    return [p for p in problems if p.severity == "error"]


def test_a_plant_without_tire_load_runs_and_skips_that_metric(tmp_path, tp_fmu):
    mapping = _mapping(tmp_path, TP_MAPPING.replace(
        'tire_load = { name = "TireCompressionForce", scale = -1.0 }', 'tire_load = ""'))
    out = tmp_path / "no_tire"
    res = hil(["--fmu", tp_fmu, "--map", mapping, "--damper", "passive", "--controller",
               "passive", "--offline", "--road", "bump", "--duration", "1", "--quiet",
               "--no-plots", "--out", out])
    assert res.returncode == 0, res.stderr[-2000:]
    s = summary(out)
    assert s["status"] == "completed"
    assert s["metrics"]["tire_load_rms"] is None and s["metrics"]["body_acc_rms"] > 0
    assert s["baseline"]["change_percent"]["tire_load_rms"] is None


@pytest.mark.realtime
def test_a_deflection_beyond_the_dbc_is_saturated_counted_and_warned(tmp_path, tp_fmu):
    # the mapping reads the deflection 20 times too large: up to ~0.9 m on the bump, beyond
    # the Sensors frame's +-0.328 m
    mapping = _mapping(tmp_path, TP_MAPPING.replace(
        'susp_defl = { name = "DeflectionMM", unit = "mm" }',
        'susp_defl = { name = "DeflectionMM", unit = "mm", scale = 20.0 }'))
    out = tmp_path / "sat"
    res = hil(["--fmu", tp_fmu, "--map", mapping, "--damper", "passive", "--controller",
               "passive", "--road", "bump", "--duration", "1", "--rate", "200",
               "--watchdog-ms", "200", "--quiet", "--no-plots", "--compare", "none",
               "--out", out])
    assert res.returncode == 3, res.stderr[-2000:]  # degraded, not an exit at the first tick
    s = summary(out)
    saturated = s["can"]["saturated"]["Sensors.susp_defl"]
    defl = load_channels(out)["susp_defl"]
    assert saturated == int(np.sum(np.abs(defl) > 0.32767)) > 0
    assert s["status"] == "degraded" and any("saturated" in r for r in s["verdict"]["reasons"])
    warnings = [p for p in check_fmu(tp_fmu, mapping, damper="passive")
                if p.severity == "warning" and "susp_defl" in p.message]
    assert not warnings  # nothing declared, first value 0: no warning yet ...
    big = _mapping(tmp_path, TP_MAPPING.replace(
        'susp_defl = { name = "DeflectionMM", unit = "mm" }',
        'susp_defl = { name = "DeflectionMM", unit = "mm", offset = 0.5 }'))
    found = [p for p in check_fmu(tp_fmu, big, damper="passive") if "susp_defl" in p.message]
    assert found and found[0].severity == "warning" and "first value 0.5" in found[0].message


def test_a_missing_shared_library_is_found_by_check_before_a_run(tmp_path):
    fmu = builders.build_with_missing_library(tmp_path / "lib")
    problems = _errors(check_fmu(fmu, damper="passive", controller="passive"))
    assert len(problems) == 1 and "libhiltestdep.so" in problems[0].message
    out = tmp_path / "never"
    res = hil(["--fmu", fmu, "--damper", "passive", "--controller", "passive", "--offline",
               "--road", "bump", "--duration", "0.2", "--out", out])
    one_line_error(res, "libhiltestdep.so")
    assert not out.exists()


def test_fmi3_array_variables_are_refused_for_scalar_roles(tmp_path):
    src = plant_fmu.fmu_path("quarter_car", 3)
    arrays = builders.rewrite(src, tmp_path / "arrays.fmu", lambda xml: xml.replace(
        'description="Body (sprung mass) acceleration zs\'\'" unit="m/s2"/>',
        'description="Body (sprung mass) acceleration zs\'\'" unit="m/s2">'
        '<Dimension start="3"/></Float64>', 1))
    problems = _errors(check_fmu(arrays))
    assert len(problems) == 1 and "array variable" in problems[0].message
    assert "body_acc" in problems[0].subject
    res = hil(["--fmu", arrays, "--offline", "--road", "bump", "--duration", "0.2",
               "--out", tmp_path / "never"])
    one_line_error(res, "array variable")


def test_a_broken_model_description_is_one_line(tmp_path):
    broken = builders.rewrite(plant_fmu.fmu_path("quarter_car", 2), tmp_path / "broken.fmu",
                              lambda xml: xml[: len(xml) // 2])
    problems = _errors(check_fmu(broken))
    assert len(problems) == 1 and "unreadable model description" in problems[0].message
    res = hil(["--fmu", broken, "--offline", "--out", tmp_path / "never"])
    one_line_error(res, "unreadable model description")


def _demand_range(folder):
    c = load_channels(Path(folder))["c_demand"]
    return float(c.min()), float(c.max())


@pytest.mark.realtime
def test_the_ecu_process_runs_with_the_runs_set_values(tmp_path):
    args = ["--road", "bump", "--duration", "2", "--controller", "sh-add", "--damper", "ideal",
            "--sensors", "ideal", "--set", "c_min=800", "--set", "c_max=3000", "--law-option",
            "alpha=9.5", "--quiet", "--no-plots", "--compare", "none"]
    off = hil([*args, "--offline", "--out", tmp_path / "off"])
    assert off.returncode == 0, off.stderr[-2000:]
    # the numbers are compared, not the real-time quality of a shared machine
    rt = hil([*args, "--accept-degraded", "--out", tmp_path / "rt"])
    assert rt.returncode == 0, rt.stderr[-2000:]
    assert _demand_range(tmp_path / "off") == _demand_range(tmp_path / "rt") == (800.0, 3000.0)
    a, b = summary(tmp_path / "off"), summary(tmp_path / "rt")
    assert b["metrics"]["body_acc_rms"] == pytest.approx(a["metrics"]["body_acc_rms"], rel=0.01)
    ecu = json.loads((tmp_path / "rt" / "ecu_summary.json").read_text())["parameters"]
    assert ecu["vehicle"]["c_min"] == 800.0 and ecu["vehicle"]["c_max"] == 3000.0
    assert ecu == a["ecu"]["parameters"]  # the same core offline and in ecu-run
    assert "c_min" in (tmp_path / "rt" / "ecu.log").read_text()


def _package_digest() -> str:
    """sha256 over every file of the installed packages (bytecode caches aside: Python
    writes those on import, the bench does not)."""
    h = hashlib.sha256()
    for pkg in PACKAGES:
        root = Path(__import__(pkg).__file__).parent
        for path in sorted(root.rglob("*")):
            if path.is_file() and "__pycache__" not in path.parts:
                h.update(str(path.relative_to(root)).encode())
                h.update(path.read_bytes())
    return h.hexdigest()


def test_characterize_and_a_run_write_nothing_into_the_package(tmp_path):
    before = _package_digest()
    out = tmp_path / "rig"
    res = hil(["characterize", out, "--current-step", "1.75", "--cycles", "1", "--no-plots"],
              timeout=300)
    assert res.returncode in (0, 1), res.stderr[-2000:]  # 1: a 3-current fit below the goal
    assert (out / "mr_coefficients.json").is_file()
    assert f"--coefficients {out / 'mr_coefficients.json'}" in res.stdout
    run = hil(["--road", "bump", "--duration", "0.2", "--offline", "--coefficients",
               out / "mr_coefficients.json", "--quiet", "--no-plots", "--out", tmp_path / "r"])
    assert run.returncode == 0, run.stderr[-2000:]
    assert _package_digest() == before
    assert os.path.samefile(Path(summary(tmp_path / "r")["config"]["ecu"]["coefficients"]),
                            out / "mr_coefficients.json")


def test_an_unbound_road_input_is_a_warning_not_silence(tmp_path, tp_fmu):
    mapping = _mapping(tmp_path, TP_MAPPING.replace('zr = "RoadHeight"', 'zr = ""'))
    warnings = [p.message for p in check_fmu(tp_fmu, mapping, damper="passive")
                if p.severity == "warning"]
    assert any("binds no road input zr" in w for w in warnings), warnings
    out = tmp_path / "flat"
    res = hil(["--fmu", tp_fmu, "--map", mapping, "--damper", "passive", "--controller",
               "passive", "--offline", "--road", "bump", "--duration", "0.3", "--no-plots",
               "--compare", "none", "--out", out])
    assert res.returncode == 0 and "warning: the plant binds no road input zr" in res.stdout
    s = summary(out)
    assert any("road does not reach it" in w for w in s["warnings"])
    assert s["metrics"]["body_acc_rms"] == 0.0  # no road, no motion: the warning was true


def test_a_binary_that_will_not_load_leaves_the_working_directory_alone(tmp_path):
    # fmpy changes into the binary's folder to load it and stays there when loading fails
    fmu = builders.build_with_missing_library(tmp_path / "lib")
    before = os.getcwd()
    assert _errors(check_fmu(fmu, damper="passive", controller="passive"))
    assert os.getcwd() == before and Path(before).is_dir()
