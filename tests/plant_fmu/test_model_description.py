"""Model descriptions, C value references and units agree; every FMU validates."""

from __future__ import annotations

import re
import zipfile

import pytest
from fmpy.validation import validate_fmu
from plant_sim import Plant, unpacked

from plant_fmu import MODELS, fmu_path

CASES = [(m, v) for m in ("quarter_car", "mr_damper_rig") for v in (2, 3)]

# the contract of docs/interfaces.md: name -> unit
CONTRACT = {
    "quarter_car": {
        "zr": "m", "current": "A", "c_cmd": "N.s/m", "body_acc": "m/s2", "wheel_acc": "m/s2",
        "susp_defl": "m", "body_vel": "m/s", "wheel_vel": "m/s", "defl_vel": "m/s",
        "tire_load": "N", "damper_force": "N", "body_pos": "m", "wheel_pos": "m",
        "ms": "kg", "mu": "kg", "ks": "N/m", "ku": "N/m", "c_passive": "N.s/m",
        "c_min": "N.s/m", "c_max": "N.s/m", "I_max": "A", "h_int": "s",
    },
    "mr_damper_rig": {"defl": "m", "defl_vel": "m/s", "current": "A", "damper_force": "N"},
}


@pytest.mark.parametrize(("model", "fmi"), CASES)
def test_fmpy_validation_finds_no_problem(model: str, fmi: int) -> None:
    assert validate_fmu(str(fmu_path(model, fmi))) == []


@pytest.mark.parametrize(("model", "fmi"), CASES)
def test_contract_names_units_and_causalities(model: str, fmi: int) -> None:
    _, md, _ = unpacked(model, fmi)
    by_name = {v.name: v for v in md.modelVariables}
    for name, unit in CONTRACT[model].items():
        assert by_name[name].unit == unit, name
    io = {"quarter_car": {"zr", "current", "c_cmd"},
          "mr_damper_rig": {"defl", "defl_vel", "current"}}[model]
    for name in CONTRACT[model]:
        expected = "input" if name in io else (
            "parameter" if by_name[name].variability == "fixed" else "output")
        assert by_name[name].causality == expected, name
    if model == "quarter_car":
        assert by_name["damper_mode"].type in ("Integer", "Int32")


@pytest.mark.parametrize("model", ["quarter_car", "mr_damper_rig"])
def test_c_enum_and_table_match_the_xml(model: str) -> None:
    """The FMI 3 FMU ships the generated C header and table: their value references,
    names and order agree with both model descriptions."""
    path = fmu_path(model, 3)
    with zipfile.ZipFile(path) as z:
        header = z.read("sources/gen/model_vars.h").decode()
        table = z.read("sources/gen/model_vars.c").decode()
    enum = {m[1]: int(m[2]) for m in re.finditer(r"VR_(\w+) = (\d+),", header)}
    rows = re.findall(r'\{"(\w+)", (VT_\w+), (CAUS_\w+), (VAR_\w+)\}', table)
    for fmi in (2, 3):
        _, md, _ = unpacked(model, fmi)
        xml = {v.name: v for v in md.modelVariables}
        assert enum == {n: v.valueReference for n, v in xml.items()}
        for vr, (name, typ, caus, var) in enumerate(rows):
            assert xml[name].valueReference == vr
            assert caus == "CAUS_" + xml[name].causality.upper()
            assert var == "VAR_" + xml[name].variability.upper()
            assert (typ == "VT_REAL") == (xml[name].type in ("Real", "Float64"))


@pytest.mark.parametrize(("model", "fmi"), CASES)
def test_the_binary_starts_from_the_xml_start_values(model: str, fmi: int) -> None:
    """Reading every parameter and input back from the C code gives the XML start value:
    the C mapping of value references to fields agrees with the XML."""
    with Plant(model, fmi) as p:
        p.init()
        for v in p.md.modelVariables:
            if v.causality not in ("parameter", "input"):
                continue
            if v.type in ("Integer", "Int32"):
                got = (p.fmu.getInteger if fmi == 2 else p.fmu.getInt32)([v.valueReference])[0]
            else:
                got = p.get(v.name)[0]
            assert got == pytest.approx(float(v.start), rel=1e-15), v.name


@pytest.mark.parametrize(("model", "fmi"), CASES)
def test_parameters_do_not_alias(model: str, fmi: int) -> None:
    """Distinct values written to every Real parameter read back unchanged."""
    spec = MODELS[model]
    values = {}
    for i, (_, v) in enumerate(spec.by_causality("parameter")):
        if v.type == "Real":
            values[v.name] = float(v.start) * (1.0 + 0.01 * (i + 1)) + (0.001 * (i + 1))
    values["mr_n"] = 2.0
    with Plant(model, fmi) as p:
        p.set(**values)
        p.init()
        assert p.get(*values) == pytest.approx(list(values.values()), rel=1e-15)


def test_units_are_declared() -> None:
    for model, fmi in CASES:
        _, md, _ = unpacked(model, fmi)
        declared = {u.name for u in md.unitDefinitions}
        used = {v.unit for v in md.modelVariables if v.unit}
        assert used <= declared
