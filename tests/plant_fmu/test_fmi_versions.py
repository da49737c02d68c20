"""FMI 2.0 and FMI 3.0 FMUs from one code base: same numbers; FMI 3 sources rebuild."""

from __future__ import annotations

import shutil
import subprocess
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu
from plant_sim import Plant, bump_road

from plant_fmu import fmu_path
from plant_fmu.build import find_compiler, fmi_header_dir

QC_OUT = ["body_acc", "wheel_acc", "susp_defl", "body_vel", "wheel_vel", "defl_vel",
          "tire_load", "damper_force", "body_pos", "wheel_pos", "field_current"]


@pytest.mark.parametrize("mode", [0, 1, 2])
def test_quarter_car_fmi2_and_fmi3_outputs_are_identical(mode: int) -> None:
    dt, n = 1e-3, 1500
    t = np.arange(n) * dt
    inputs = {"zr": bump_road(t), "current": 1.5 + 1.5 * np.sin(2 * np.pi * 2 * t),
              "c_cmd": 1200 + 2300 * (t % 0.3) / 0.3}
    runs = []
    for fmi in (2, 3):
        with Plant(fmi=fmi) as p:
            p.set(damper_mode=mode)
            p.init()
            runs.append(p.run(dt, inputs, n, QC_OUT))
    for name in QC_OUT:
        np.testing.assert_array_equal(runs[0][name], runs[1][name], err_msg=name)
    assert np.abs(runs[0]["body_acc"]).max() > 1.0


def test_rig_fmi2_and_fmi3_outputs_are_identical() -> None:
    dt, n = 1e-3, 1000
    t = np.arange(n) * dt
    x = 0.02 * np.sin(2 * np.pi * 2 * t)
    inputs = {"defl": x, "defl_vel": 0.02 * 2 * np.pi * 2 * np.cos(2 * np.pi * 2 * t),
              "current": np.where(t < 0.5, 0.5, 3.0)}
    runs = []
    for fmi in (2, 3):
        with Plant("mr_damper_rig", fmi) as p:
            p.init()
            runs.append(p.run(dt, inputs, n, ["damper_force", "field_current"]))
    np.testing.assert_array_equal(runs[0]["damper_force"], runs[1]["damper_force"])


def test_fmi3_fmu_rebuilds_from_its_own_sources(tmp_path: Path) -> None:
    """Compile sources/ of the FMI 3.0 FMU as its buildDescription.xml says, put the new
    binary into a copy of the FMU, and check it validates and simulates identically."""
    src = fmu_path("quarter_car", 3)
    work = tmp_path / "unz"
    with zipfile.ZipFile(src) as z:
        z.extractall(work)
    bd = ET.parse(work / "sources" / "buildDescription.xml").getroot()
    fileset = bd.find("BuildConfiguration/SourceFileSet")
    files = [work / "sources" / s.get("name") for s in fileset.findall("SourceFile")]
    incs = [f"-I{work / 'sources' / d.get('name')}" for d in fileset.findall("IncludeDirectory")]
    lib = next((work / "binaries").rglob("quarter_car.so"))
    lib.unlink()
    cmd = [*find_compiler().split(), "-std=c99", "-O2", "-fPIC", "-shared",
           "-fvisibility=hidden", f"-I{fmi_header_dir()}", *incs, "-o", str(lib),
           *map(str, files), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True)
    rebuilt = tmp_path / "quarter_car.fmu"
    shutil.make_archive(str(rebuilt.with_suffix("")), "zip", work)
    rebuilt.with_suffix(".zip").rename(rebuilt)
    assert validate_fmu(str(rebuilt)) == []
    kw = dict(start_values={"damper_mode": 2, "zr": 0.02, "current": 1.0}, stop_time=0.5,
              output_interval=1e-3, output=["body_acc", "damper_force"])
    a, b = simulate_fmu(str(src), **kw), simulate_fmu(str(rebuilt), **kw)
    np.testing.assert_array_equal(a["body_acc"], b["body_acc"])
