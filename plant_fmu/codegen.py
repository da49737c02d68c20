"""Generate the C variable header/table and the FMI model descriptions from
:mod:`plant_fmu.variables` (the single declaration of every variable)."""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

from .variables import ModelSpec, Variable

#: Log categories, in the order of the C enum ``LogCat`` in glue/instance.h.
LOG_CATEGORIES = (
    ("logEvents", "Life-cycle events"),
    ("logStatusWarning", "Warnings"),
    ("logStatusError", "Errors (always reported)"),
    ("logCalls", "Every FMI call"),
)

#: SI base-unit exponents (kg, m, s, A) of the units we use.
UNITS: dict[str, dict[str, int]] = {
    "s": {"s": 1},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "kg": {"kg": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "N/(m.A)": {"kg": 1, "s": -2, "A": -1},
    "N.s/(m.A)": {"kg": 1, "s": -1, "A": -1},
    "A": {"A": 1},
    "1/m2": {"m": -2},
}

_CAUS = {"independent": "CAUS_INDEPENDENT", "parameter": "CAUS_PARAMETER",
         "input": "CAUS_INPUT", "output": "CAUS_OUTPUT"}
_VARI = {"fixed": "VAR_FIXED", "tunable": "VAR_TUNABLE", "discrete": "VAR_DISCRETE",
         "continuous": "VAR_CONTINUOUS"}


def _num(x: float | int) -> str:
    return repr(int(x)) if isinstance(x, int) else repr(float(x))


def c_header(spec: ModelSpec, guid: str) -> str:
    """``model_vars.h``: identifier, GUID, value-reference enum and start values."""
    lines = [
        f"/* Generated from plant_fmu/variables.py for {spec.identifier}; do not edit. */",
        "#ifndef MODEL_VARS_H", "#define MODEL_VARS_H", "",
        f'#define MODEL_IDENTIFIER "{spec.identifier}"',
        f'#define MODEL_GUID "{guid}"', "", "enum {",
    ]
    lines += [f"    VR_{v.name} = {i}," for i, v in enumerate(spec.variables)]
    lines += [f"    VR_COUNT = {len(spec.variables)}", "};", ""]
    for v in spec.variables:
        if v.start is not None:
            lines.append(f"#define START_{v.name} ({_num(v.start)})")
    lines += ["", "#endif", ""]
    return "\n".join(lines)


def c_table(spec: ModelSpec) -> str:
    """``model_vars.c``: the table the generic glue checks calls against."""
    rows = [
        f'    {{"{v.name}", {"VT_REAL" if v.type == "Real" else "VT_INTEGER"}, '
        f"{_CAUS[v.causality]}, {_VARI[v.variability]}}},"
        for v in spec.variables
    ]
    return "\n".join([
        f"/* Generated from plant_fmu/variables.py for {spec.identifier}; do not edit. */",
        '#include "model_api.h"', '#include "model_vars.h"', "",
        "const VarInfo MODEL_VARS[VR_COUNT] = {", *rows, "};",
        "const size_t MODEL_N_VARS = VR_COUNT;", "",
    ])


def _units_used(spec: ModelSpec) -> list[str]:
    used = {v.unit for v in spec.variables if v.unit}
    missing = used - UNITS.keys()
    if missing:
        raise ValueError(f"units without a definition: {sorted(missing)}")
    return [u for u in UNITS if u in used]


def _unit_defs(spec: ModelSpec, indent: str) -> list[str]:
    out = [f"{indent}<UnitDefinitions>"]
    for u in _units_used(spec):
        exps = " ".join(f'{k}="{e}"' for k, e in UNITS[u].items())
        out += [f'{indent}  <Unit name={quoteattr(u)}>', f"{indent}    <BaseUnit {exps}/>",
                f"{indent}  </Unit>"]
    return out + [f"{indent}</UnitDefinitions>"]


def _log_categories(indent: str) -> list[str]:
    out = [f"{indent}<LogCategories>"]
    out += [f'{indent}  <Category name="{n}" description="{d}"/>' for n, d in LOG_CATEGORIES]
    return out + [f"{indent}</LogCategories>"]


def _type_attrs(v: Variable) -> str:
    parts = []
    if v.unit:
        parts.append(f"unit={quoteattr(v.unit)}")
    if v.min is not None:
        parts.append(f'min="{_num(v.min)}"')
    if v.max is not None:
        parts.append(f'max="{_num(v.max)}"')
    if v.start is not None:
        parts.append(f'start="{_num(v.start)}"')
    return " ".join(parts)


def _initial(v: Variable) -> str:
    if v.causality == "parameter":
        return ' initial="exact"'
    if v.causality == "output":
        return ' initial="calculated"'
    return ""


def model_description_fmi2(spec: ModelSpec, guid: str) -> str:
    """FMI 2.0 Co-Simulation ``modelDescription.xml``."""
    x = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        '<fmiModelDescription fmiVersion="2.0"',
        f'  modelName="{spec.identifier}" guid="{guid}"',
        f"  description={quoteattr(spec.description)}",
        '  generationTool="suspension-hil plant_fmu" variableNamingConvention="flat"',
        '  numberOfEventIndicators="0">',
        f'  <CoSimulation modelIdentifier="{spec.identifier}"',
        '    canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true"',
        '    canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true"/>',
        *_unit_defs(spec, "  "),
        *_log_categories("  "),
        f'  <DefaultExperiment startTime="0" stopTime="{spec.default_stop_time!r}" '
        f'stepSize="{spec.default_step!r}"/>',
        "  <ModelVariables>",
    ]
    for i, v in enumerate(spec.variables):
        x.append(f"    <!-- index {i + 1} -->")
        x.append(
            f'    <ScalarVariable name={quoteattr(v.name)} valueReference="{i}" '
            f'causality="{v.causality}" variability="{v.variability}"{_initial(v)}'
        )
        x.append(f"      description={quoteattr(v.description)}>")
        x.append(f"      <{v.type} {_type_attrs(v)}/>".replace(" />", "/>"))
        x.append("    </ScalarVariable>")
    x += ["  </ModelVariables>", "  <ModelStructure>", "    <Outputs>"]
    outs = [i for i, _ in spec.by_causality("output")]
    x += [f'      <Unknown index="{i + 1}"/>' for i in outs]
    x += ["    </Outputs>", "    <InitialUnknowns>"]
    x += [f'      <Unknown index="{i + 1}"/>' for i in outs]
    x += ["    </InitialUnknowns>", "  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(x)


def model_description_fmi3(spec: ModelSpec, guid: str) -> str:
    """FMI 3.0 Co-Simulation ``modelDescription.xml``."""
    x = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        '<fmiModelDescription fmiVersion="3.0"',
        f'  modelName="{spec.identifier}" instantiationToken="{guid}"',
        f"  description={quoteattr(spec.description)}",
        '  generationTool="suspension-hil plant_fmu" variableNamingConvention="flat">',
        f'  <CoSimulation modelIdentifier="{spec.identifier}"',
        '    canHandleVariableCommunicationStepSize="true" canGetAndSetFMUState="true"',
        '    canSerializeFMUState="true" hasEventMode="false"',
        '    providesIntermediateUpdate="false" canReturnEarlyAfterIntermediateUpdate="false"/>',
        *_unit_defs(spec, "  "),
        *_log_categories("  "),
        f'  <DefaultExperiment startTime="0" stopTime="{spec.default_stop_time!r}" '
        f'stepSize="{spec.default_step!r}"/>',
        "  <ModelVariables>",
    ]
    for i, v in enumerate(spec.variables):
        tag = "Float64" if v.type == "Real" else "Int32"
        x.append(
            f'    <{tag} name={quoteattr(v.name)} valueReference="{i}" '
            f'causality="{v.causality}" variability="{v.variability}"{_initial(v)}'
        )
        x.append(f"      description={quoteattr(v.description)} {_type_attrs(v)}/>"
                 .replace(" />", "/>"))
    x += ["  </ModelVariables>", "  <ModelStructure>"]
    outs = [i for i, _ in spec.by_causality("output")]
    x += [f'    <Output valueReference="{i}"/>' for i in outs]
    x += [f'    <InitialUnknown valueReference="{i}"/>' for i in outs]
    x += ["  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(x)


def build_description(identifier: str, sources: list[str], include_dirs: list[str]) -> str:
    """FMI 3.0 ``sources/buildDescription.xml`` (paths relative to ``sources/``)."""
    x = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        '<fmiBuildDescription fmiVersion="3.0">',
        f'  <BuildConfiguration modelIdentifier="{identifier}">',
        '    <SourceFileSet language="C99">',
        *[f'      <SourceFile name="{s}"/>' for s in sources],
        *[f'      <IncludeDirectory name="{d}"/>' for d in include_dirs],
        "    </SourceFileSet>",
        '    <Library name="m"/>',
        "  </BuildConfiguration>",
        "</fmiBuildDescription>",
        "",
    ]
    return "\n".join(x)
