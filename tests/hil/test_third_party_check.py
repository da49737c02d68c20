"""``hil-run check`` on good and broken plants: one line per problem, naming the variable or
file and the fix, and a non-zero exit code."""

import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import pytest

import plant_fmu
from hil.check import check_fmu
from hil.cli import main as cli_main
from hil.config import RunConfig
from hil.errors import ConfigError
from hil.run import plan_run

sys.path.insert(0, str(Path(__file__).parent / "fmus"))
import builders  # noqa: E402

pytest.importorskip("pythonfmu")


@pytest.fixture(scope="module")
def ours():
    return plant_fmu.fmu_path("quarter_car", 2)


@pytest.fixture(scope="module")
def tp_units(tmp_path_factory):
    d = tmp_path_factory.mktemp("tpc")
    fmu = builders.build_pythonfmu("ThirdPartyCar.py", d)
    return builders.declare_units(fmu, d / "ThirdPartyCarUnits.fmu",
                                  {"DeflectionMM": ("mm", 1e-3, "m"),
                                   "BodyAcceleration": ("m/s2", 1.0, "m/s2")})


def _errors(problems):
    return [p for p in problems if p.severity == "error"]


def _one_error(capsys, argv):
    # a plant with its own damper runs with --damper passive (check defaults to the run's mr)
    rc = cli_main(["check", *[str(a) for a in argv], "--damper", "passive"])
    out = capsys.readouterr().out
    lines = [ln for ln in out.splitlines() if ln.startswith("error:")]
    assert rc == 1, out
    assert len(lines) == 1, out
    return lines[0]


def test_our_fmu_passes_and_its_variables_are_listed(capsys, ours):
    assert cli_main(["check", str(ours), "--controller", "mixed", "--damper", "mr"]) == 0
    out = capsys.readouterr().out
    assert "FMI 2.0, co-simulation" in out
    for section in ("inputs (", "outputs (", "parameters ("):
        assert section in out
    assert "zr" in out and "body_acc" in out and "m/s2" in out and "317.5" in out
    assert "0 error(s)" in out


def test_cli_routes_both_spellings_to_check(capsys, ours):
    assert cli_main(["check", str(ours), "-q"]) == 0
    assert cli_main(["--fmu", str(ours), "--check"]) == 0
    assert capsys.readouterr().out.count("the bench can run it") == 2


def test_not_a_zip(capsys, tmp_path):
    bad = tmp_path / "model.fmu"
    bad.write_text("not an archive")
    line = _one_error(capsys, [bad])
    assert "model.fmu" in line and "not a zip" in line and "give a .fmu file" in line


def test_no_binary_for_this_platform(capsys, tmp_path, ours):
    copy = builders.rewrite(ours, tmp_path / "nobin.fmu",
                            drop=lambda f: f.startswith(f"binaries/{fmpy.platform}/"))
    line = _one_error(capsys, [copy])
    assert f"binaries/{fmpy.platform}/quarter_car.so is missing" in line
    assert "re-export the FMU for" in line


def test_fmi_1_is_refused(capsys, tmp_path, ours):
    copy = builders.rewrite(ours, tmp_path / "fmi1.fmu",
                            lambda xml: xml.replace('fmiVersion="2.0"', 'fmiVersion="1.0"'))
    line = _one_error(capsys, [copy])
    assert "FMI 1.0" in line and "re-export it as FMI 2.0 or 3.0" in line


def test_missing_variable(capsys, tmp_path, tp_units):
    m = tmp_path / "m.toml"
    m.write_text('[inputs]\nzr = "RoadHeight"\n[outputs]\nbody_acc = "BodyAcceleration"\n'
                 'wheel_acc = "WheelAcceleration"\nsusp_defl = "Deflection"\n'
                 'tire_load = "TireCompressionForce"\n')
    line = _one_error(capsys, [tp_units, "--map", m])
    assert "'Deflection'" in line and "no such variable" in line
    assert "DeflectionMM" in line and "fix the name in the mapping file" in line


def test_wrong_causality(capsys, tmp_path, tp_units):
    m = tmp_path / "m.toml"
    m.write_text('[inputs]\nzr = "SprungMass"\n[outputs]\nbody_acc = "BodyAcceleration"\n'
                 'wheel_acc = "WheelAcceleration"\nsusp_defl = "DeflectionMM"\n')
    line = _one_error(capsys, [tp_units, "--map", m])
    assert "'SprungMass'" in line and "causality parameter" in line
    assert "needs causality input" in line and "RoadHeight" in line


def test_unit_mismatch(capsys, tmp_path, tp_units):
    m = tmp_path / "m.toml"
    m.write_text('[inputs]\nzr = "RoadHeight"\n[outputs]\nbody_acc = "BodyAcceleration"\n'
                 'wheel_acc = "WheelAcceleration"\n'
                 'susp_defl = { name = "DeflectionMM", unit = "N" }\n')
    line = _one_error(capsys, [tp_units, "--map", m])
    assert "'DeflectionMM'" in line and "N (a force)" in line and "mm (a length)" in line
    assert "fix the unit in the mapping file" in line


def test_pythonfmu_model_structure_is_only_a_warning(tp_units):
    problems = check_fmu(tp_units)
    # PythonFMU leaves ModelStructure/InitialUnknowns empty; fmpy flags it, the FMU runs
    assert any("InitialUnknowns" in p.message and p.severity == "warning" for p in problems)
    # without a mapping, the roles it cannot bind by name are errors
    assert any("the bench needs body_acc" in p.message for p in _errors(problems))


def test_system_file_is_checked_and_its_wiring_too(tmp_path, tp_units):
    good = tmp_path / "sys.toml"
    text = f"""
[system]
connections = ["car.DeflectionMM -> damper.defl", "car.DeflectionRate -> damper.defl_vel",
               "damper.damper_force -> car.DamperForceIn"]
[fmus.car]
path = "{tp_units}"
[fmus.damper]
path = "builtin:mr_damper_rig"
[inputs]
zr = "car.RoadHeight"
current = "damper.current"
[outputs]
body_acc = "car.BodyAcceleration"
wheel_acc = "car.WheelAcceleration"
susp_defl = "car.DeflectionMM"
"""
    good.write_text(text)
    assert _errors(check_fmu(good)) == []
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("damper.damper_force -> car.DamperForceIn",
                                "damper.damper_force -> car.SprungMass"))
    errors = _errors(check_fmu(bad))
    assert len(errors) == 1
    assert "car.SprungMass" in errors[0].message and "causality parameter" in errors[0].message


def _copy(src, dst, rename=lambda n: n, drop=lambda n: False):
    """A copy of the FMU ``src`` with its member names renamed and some dropped."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for name in zin.namelist():
            if not drop(name):
                zout.writestr(rename(name), zin.read(name))
    return dst


def _damaged(src, dst):
    """``src`` with bytes in the middle of its first compressed member zeroed."""
    data = bytearray(Path(src).read_bytes())
    with zipfile.ZipFile(src) as zf:
        info = max(zf.infolist(), key=lambda i: i.compress_size)
    start = info.header_offset + 30 + len(info.filename) + len(info.extra)
    data[start + info.compress_size // 2: start + info.compress_size // 2 + 64] = bytes(64)
    Path(dst).write_bytes(bytes(data))
    return dst


ARCHIVES = {  # name -> (make the FMU from ours, the words of its one line)
    "windows-paths": (lambda src, dst: _copy(src, dst, lambda n: n.replace("/", "\\")),
                      ("Windows paths", "binaries\\linux64", "forward slashes")),
    "no-model-description": (lambda src, dst: _copy(src, dst,
                                                   drop=lambda n: n == "modelDescription.xml"),
                             ("holds no modelDescription.xml",)),
    "no-binary": (lambda src, dst: _copy(src, dst, drop=lambda n: n.startswith("binaries/")),
                  ("has no binary for this platform", f"binaries/{fmpy.platform}/")),
    "damaged": (_damaged, ("damaged zip archive",)),
    "truncated": (lambda src, dst: dst.write_bytes(src.read_bytes()[:300]) and dst,
                  ("not a zip archive",)),
}


@pytest.mark.parametrize("kind", sorted(ARCHIVES))
def test_an_archive_fmpy_cannot_take_is_one_line_in_check_and_in_the_run(tmp_path, ours,
                                                                       kind):
    make, words = ARCHIVES[kind]
    fmu = make(Path(ours), tmp_path / f"{kind}.fmu")
    errors = _errors(check_fmu(fmu))
    assert len(errors) == 1 and all(w in errors[0].message for w in words), errors
    out = tmp_path / "never"
    res = subprocess.run([sys.executable, "-m", "hil.cli", "--fmu", str(fmu), "--offline",
                          "--duration", "0.1", "--out", str(out)], capture_output=True,
                         text=True, timeout=180)
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1, res.stderr[-3000:]
    assert lines[0].startswith("hil-run: error:") and errors[0].message in lines[0]
    assert not out.exists()


def test_check_and_the_run_name_the_same_first_problem(tmp_path, tp_units):
    # two problems: no binary (the file) and a unit the role cannot take (the mapping)
    fmu = _copy(tp_units, tmp_path / "nobin.fmu", drop=lambda n: n.startswith("binaries/"))
    m = tmp_path / "m.toml"
    m.write_text('[outputs]\nsusp_defl = { name = "DeflectionMM", unit = "N" }\n')
    for mapping, first in ((m, "has no binary for this platform"), (None, None)):
        found = check_fmu(fmu, mapping, damper="passive")
        error = _errors(found)[0]
        assert first is None or first in error.message
        with pytest.raises(ConfigError) as err:
            plan_run(RunConfig(fmu=fmu, mapping=mapping, damper="passive", offline=True))
        assert str(err.value).startswith(f"{error.subject}: {error.message}")
    # with the binary back, both stop at the mapping's unit
    error = _errors(check_fmu(tp_units, m, damper="passive"))[0]
    assert "N (a force)" in error.message
    with pytest.raises(ConfigError) as err:
        plan_run(RunConfig(fmu=tp_units, mapping=m, damper="passive", offline=True))
    assert str(err.value).startswith(f"{error.subject}: {error.message}")
