"""Mapping files: which variable of a third-party FMU plays each of the bench's roles.

A mapping file is TOML (format in docs/third-party-fmu.md)::

    [inputs]                      # role = "FMU variable" or a table
    zr = "RoadProfile"
    current = { name = "CoilCurrent", unit = "mA" }

    [outputs]
    body_acc = "BodyAcc"
    susp_defl = { name = "Deflection", unit = "mm" }
    tire_load = { name = "TireForce", scale = -1.0 }   # sign convention differs

    [parameters]                  # start values, applied before initialisation
    BodyMass = 317.5              # in the FMU's unit of the variable
    SpringRate = "20 kN/m"        # or with a unit: converted to the FMU's declared unit

The unit of a variable is the mapping's ``unit`` if given, else the unit the FMU declares;
the value is converted to (or from) the role's SI unit with :mod:`hil.units`, times
``scale``, plus ``offset`` (in the role's unit, or with its own: ``offset = "2 mm"``):
``bench = scale * k_unit * fmu + offset``.
A role the file does not mention binds to the FMU variable of the role's name, if any; a
role mapped to ``""`` stays unbound. Without a file every role binds by name
(:func:`default_binding`) and the binding's notes list the roles left unbound.
"""

from __future__ import annotations

import difflib
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from hil.errors import ConfigError
from hil.plant.binding import (
    DRIVEN_INPUTS,
    INPUT_ROLES,
    OPTIONAL_INPUTS,
    OUTPUT_ROLES,
    Binding,
    VarBinding,
)
from hil.units import Unit, compatible, describe, parse_unit, quantity, split_quantity

REAL_TYPES = ("Real", "Float64")


@dataclass(frozen=True)
class Problem:
    """One finding of a check: what it concerns, what is wrong and how to fix it."""

    subject: str
    message: str
    severity: str = "error"  # "error" or "warning"
    #: the error the finding was made of, raised again by ``hil-run check --debug``
    cause: BaseException | None = field(default=None, compare=False, repr=False)

    def __str__(self) -> str:
        return f"{self.severity}: {self.subject}: {self.message}"


@dataclass(frozen=True)
class RoleSpec:
    """One line of a mapping file's [inputs] or [outputs]."""

    role: str
    name: str
    unit: str | None = None
    scale: float = 1.0
    offset: float = 0.0


@dataclass
class MappingFile:
    """The parsed contents of a mapping file (not yet checked against an FMU)."""

    path: Path | None
    inputs: dict[str, RoleSpec | None]
    outputs: dict[str, RoleSpec | None]
    parameters: dict[str, object]

    def completed(self, variables: Mapping[str, object]) -> MappingFile:
        """This mapping plus, for every role it does not mention, the FMU variable named
        after the role (a mapping file only states what differs from the built-in names);
        roles mapped to "" stay unbound."""
        auto = implicit_mapping(variables)
        ins = {**auto.inputs, **self.inputs}
        outs = {**auto.outputs, **self.outputs}
        return MappingFile(self.path, {k: v for k, v in ins.items() if v is not None},
                           {k: v for k, v in outs.items() if v is not None},
                           dict(self.parameters))


def read_toml(path: Path, what: str) -> dict:
    """A TOML file as a dict; ConfigError naming ``what`` and the file when it is unreadable."""
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"cannot read the {what} '{path}': {exc.strerror or exc}") from exc
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{what} '{path}' is not valid TOML: {exc}") from exc


def read_mapping(path: str | Path) -> MappingFile:
    """Parse a mapping file; ConfigError (naming the file and key) on a malformed one."""
    path = Path(path)
    data = read_toml(path, "mapping file")
    return parse_mapping(data, path)


def parse_mapping(data: Mapping[str, object], path: Path | None = None) -> MappingFile:
    """Build a MappingFile from already-parsed TOML data."""
    where = f"mapping file '{path}'" if path else "mapping"
    extra = set(data) - {"inputs", "outputs", "parameters"}
    if extra:
        raise ConfigError(f"{where}: unknown section(s) {', '.join(sorted(extra))}; "
                          "use [inputs], [outputs] and [parameters]")
    sections = {}
    for section, roles in (("inputs", INPUT_ROLES), ("outputs", OUTPUT_ROLES)):
        table = data.get(section, {})
        if not isinstance(table, dict):
            raise ConfigError(f"{where}: [{section}] must be a table of role = variable")
        specs = {}
        for role, value in table.items():
            if role not in roles:
                close = difflib.get_close_matches(role, roles, n=1)
                hint = f"did you mean '{close[0]}'? " if close else ""
                raise ConfigError(f"{where}: [{section}] has no role '{role}'; {hint}roles: "
                                  f"{', '.join(roles)}")
            specs[role] = _role_spec(role, value, f"{where} [{section}] {role}")
        sections[section] = specs  # None marks a role the file leaves unbound on purpose
    params = data.get("parameters", {})
    if not isinstance(params, dict):
        raise ConfigError(f"{where}: [parameters] must be a table of name = value")
    for name, value in params.items():
        if not isinstance(value, bool | int | float | str):
            raise ConfigError(f"{where}: [parameters] {name} must be a number, boolean or "
                              f"string, not {type(value).__name__}")
    return MappingFile(path, sections["inputs"], sections["outputs"], dict(params))


def _role_spec(role: str, value: object, where: str) -> RoleSpec | None:
    if value == "":
        return None  # explicitly unbound
    if isinstance(value, str):
        return RoleSpec(role, value)
    if not isinstance(value, dict) or not isinstance(value.get("name"), str):
        raise ConfigError(f"{where}: give \"variable\" or {{ name = \"variable\", unit = ..., "
                          "scale = ..., offset = ... }")
    unknown = set(value) - {"name", "unit", "scale", "offset"}
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(sorted(unknown))}; "
                          "use name, unit, scale, offset")
    try:
        scale = float(value.get("scale", 1.0))
    except (TypeError, ValueError):
        raise ConfigError(f"{where}: scale must be a number") from None
    offset = quantity(value.get("offset", 0.0), {**INPUT_ROLES, **OUTPUT_ROLES}[role],
                      f"{where}: offset")
    if scale == 0.0:
        raise ConfigError(f"{where}: scale must not be 0")
    unit = value.get("unit")
    if unit is not None and not isinstance(unit, str):
        raise ConfigError(f"{where}: unit must be a string such as \"mm\"")
    return RoleSpec(role, value["name"], unit, scale, offset)


# -- checking against an FMU --------------------------------------------------------------

def _missing(name: str, variables: Mapping[str, object], role: str) -> Problem:
    close = difflib.get_close_matches(name, list(variables), n=3)
    hint = f"did you mean {', '.join(close)}? " if close else ""
    return Problem(f"'{name}'", f"no such variable in the FMU (role {role}); {hint}"
                   "fix the name in the mapping file")


def _names_of(variables: Mapping[str, object], causalities: tuple[str, ...]) -> str:
    names = [n for n, v in variables.items() if v.causality in causalities
             and v.type in REAL_TYPES]
    return ", ".join(names[:8]) + (" ..." if len(names) > 8 else "") if names else "none"


def resolve_role(spec: RoleSpec, kind: str, variables: Mapping[str, object],
                 unit_defs: dict[str, Unit] | None = None
                 ) -> tuple[VarBinding | None, list[Problem]]:
    """Check one role against the FMU's variables; return its binding and the problems."""
    role_unit = (INPUT_ROLES if kind == "input" else OUTPUT_ROLES)[spec.role]
    info = variables.get(spec.name)
    if info is None:
        return None, [_missing(spec.name, variables, spec.role)]
    problems: list[Problem] = []
    subject = f"'{spec.name}'"
    if getattr(info, "dimensions", 0):
        problems.append(Problem(subject, f"is an FMI 3 array variable ({info.dimensions} "
                                f"dimension(s)); role {spec.role} needs a scalar: map one "
                                "element exposed as its own variable"))
    if info.type not in REAL_TYPES:
        problems.append(Problem(subject, f"is {info.type}; role {spec.role} needs a Real "
                                "(Float64) variable"))
    allowed = ("input",) if kind == "input" else ("output", "local")
    if info.causality not in allowed:
        problems.append(Problem(subject, f"has causality {info.causality}; role {spec.role} "
                                f"needs causality {' or '.join(allowed)}: map one of "
                                f"{_names_of(variables, allowed)}"))
    elif kind == "input" and info.variability not in ("continuous", "discrete"):
        problems.append(Problem(subject, f"has variability {info.variability}; the bench "
                                "changes inputs every step, so it must be continuous or "
                                "discrete"))
    if kind == "output" and info.variability == "constant":
        problems.append(Problem(subject, f"is a constant; role {spec.role} needs a variable "
                                "that changes"))
    k, unit_problems = _unit_factor(spec, info, role_unit, unit_defs)
    problems += unit_problems
    if any(p.severity == "error" for p in problems):
        return None, problems
    return VarBinding(spec.name, spec.scale * k, spec.offset), problems


def _unit_factor(spec: RoleSpec, info: object, role_unit: str,
                 unit_defs: dict[str, Unit] | None) -> tuple[float, list[Problem]]:
    subject = f"'{spec.name}'"
    declared = info.unit or None
    problems: list[Problem] = []
    try:
        target = parse_unit(role_unit)
        d_unit = parse_unit(declared, unit_defs) if declared else None
    except ConfigError as exc:
        if spec.unit is None:
            return 1.0, [Problem(subject, f"declares {exc}; give the unit in the mapping file "
                                 "(unit = \"...\")")]
        d_unit = None
    try:
        m_unit = parse_unit(spec.unit, unit_defs) if spec.unit else None
    except ConfigError as exc:
        return 1.0, [Problem(subject, f"mapping file gives {exc}")]
    if m_unit and d_unit and not compatible(m_unit, d_unit):
        return 1.0, [Problem(subject, f"the mapping says {m_unit.name} ({describe(m_unit)}) "
                             f"but the FMU declares {d_unit.name} ({describe(d_unit)}); "
                             "fix the unit in the mapping file")]
    if m_unit and d_unit and m_unit.factor != d_unit.factor:
        problems.append(Problem(subject, f"the mapping's unit {m_unit.name} overrides the "
                                f"FMU's declared {d_unit.name}", "warning"))
    unit = m_unit or d_unit
    if unit is None:
        return 1.0, problems
    if not compatible(unit, target):
        problems.append(Problem(subject, f"is in {unit.name} ({describe(unit)}) but role "
                                f"{spec.role} needs {target.name} ({describe(target)}); map "
                                "a variable of that quantity"))
        return 1.0, problems
    return unit.factor / target.factor, problems


def parameter_in_fmu_units(name: str, value: object, info: object,
                     unit_defs: dict[str, Unit] | None) -> tuple[object, Problem | None]:
    """A Real parameter's start value given as text with a unit (``"20 kN/m"``), in the
    FMU's declared unit of the variable; other values as they are."""
    if info.type not in REAL_TYPES or not isinstance(value, str):
        return value, None
    subject = f"'{name}'"
    parts = split_quantity(value)
    if parts is None:
        return value, Problem(subject, f"is {info.type} but the value is text '{value}'")
    if not parts[1]:
        return float(parts[0]), None
    if not info.unit:
        return value, Problem(subject, f"declares no unit, so '{value}' cannot be converted; "
                              "give a plain number in the FMU's own unit")
    try:
        return quantity(value, parse_unit(info.unit, unit_defs)), None
    except ConfigError as exc:
        return value, Problem(subject, str(exc))


def parameter_values(parameters: Mapping[str, object], variables: Mapping[str, object],
                     unit_defs: dict[str, Unit] | None = None
                     ) -> tuple[dict[str, object], list[Problem]]:
    """The start values in the FMU's units (text with a unit converted), and the values that
    name no settable variable or cannot be converted."""
    out: dict[str, object] = {}
    problems = []
    for name, value in parameters.items():
        info = variables.get(name)
        out[name] = value
        if info is None:
            problems.append(_missing(name, variables, "[parameters]"))
        elif info.causality not in ("parameter", "input"):
            problems.append(Problem(f"'{name}'", f"has causality {info.causality}; only "
                                    "parameters and inputs take start values"))
        elif info.variability == "constant":
            problems.append(Problem(f"'{name}'", "is a constant; it takes no start value"))
        else:
            out[name], problem = parameter_in_fmu_units(name, value, info, unit_defs)
            problems += [problem] if problem else []
    return out, problems


def resolve(mapping: MappingFile, variables: Mapping[str, object],
            unit_defs: dict[str, Unit] | None = None) -> tuple[Binding, list[Problem]]:
    """The Binding of a mapping against an FMU's variables, and every problem found."""
    params, param_problems = parameter_values(mapping.parameters, variables, unit_defs)
    binding = Binding(parameters=params)
    problems: list[Problem] = []
    for kind, specs, target in (("input", mapping.inputs, binding.inputs),
                                ("output", mapping.outputs, binding.outputs)):
        for role, spec in specs.items():
            if spec is None:
                continue
            if kind == "input" and role not in DRIVEN_INPUTS:
                problems.append(Problem(f"role {role}", "the bench does not drive this input "
                                        "itself; wire the FMU's force input to the MR damper "
                                        "FMU in a system file (docs/third-party-fmu.md)"))
                continue
            vb, found = resolve_role(spec, kind, variables, unit_defs)
            problems += found
            if vb is not None:
                target[role] = vb
    problems += param_problems
    binding.notes += [str(p) for p in problems if p.severity != "error"]
    return binding, problems


def raise_first(problems: list[Problem], source: str) -> None:
    """Raise ConfigError with the first error of ``problems``, if any."""
    errors = [p for p in problems if p.severity == "error"]
    if errors:
        more = (f" (and {len(errors) - 1} more problem(s); run `hil-run check` to list them)"
                if len(errors) > 1 else "")
        raise ConfigError(f"{source}: {errors[0].subject}: {errors[0].message}{more}")


def load_binding(path: str | Path, variables: Mapping[str, object],
                 unit_defs: dict[str, Unit] | None = None) -> Binding:
    """The Binding a mapping file gives for an FMU; ConfigError on the first problem."""
    mapping = read_mapping(path).completed(variables)
    binding, problems = resolve(mapping, variables, unit_defs)
    raise_first(problems, f"mapping file '{path}'")
    return binding


def implicit_mapping(variables: Mapping[str, object]) -> MappingFile:
    """The mapping the bench assumes without a file: every role bound to its own name."""
    ins = {r: RoleSpec(r, r) for r in DRIVEN_INPUTS if r in variables
           and variables[r].causality == "input"}
    outs = {r: RoleSpec(r, r) for r in OUTPUT_ROLES if r in variables
            and variables[r].causality in ("output", "local")}
    return MappingFile(None, ins, outs, {})


def default_binding(variables: Mapping[str, object],
                    unit_defs: dict[str, Unit] | None = None) -> Binding:
    """Bind every role by its built-in name; the notes list the roles left unbound."""
    binding, problems = resolve(implicit_mapping(variables), variables, unit_defs)
    raise_first(problems, "binding by name (no mapping file)")
    unbound_in = [r for r in DRIVEN_INPUTS if r not in binding.inputs and r not in OPTIONAL_INPUTS]
    unbound_out = [r for r in OUTPUT_ROLES if r not in binding.outputs]
    if unbound_in or unbound_out:
        parts = ([f"inputs {', '.join(unbound_in)}"] if unbound_in else []) + \
                ([f"outputs {', '.join(unbound_out)}"] if unbound_out else [])
        binding.notes.append("no mapping file: the FMU has no variable named after the "
                             f"role(s) {'; '.join(parts)}; these are not bound (give a "
                             "mapping file with --map to bind them)")
    return binding
