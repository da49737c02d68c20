"""``hil-run check``: will this FMU (and mapping) run on the bench? Answered without running.

Checks, in order: the file is a zip with a model description; FMI 2.0 or 3.0 (FMI 1.0 is
refused); a co-simulation or Model Exchange interface; a binary for this platform; fmpy's
validation (schema and variable problems are errors, incomplete ``ModelStructure`` lists are
warnings: many exporters write them so and the FMU still runs); each mapped variable present
with the right causality, type, variability and a compatible unit; the roles the bench needs
(and, with ``--controller``, the roles the controller needs). A system file (``.toml``) is
checked component by component, then wired. Each problem is one line naming the variable or
file and the fix; the exit code is 1 when there is an error, 0 otherwise.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import fmpy
from fmpy.validation import validate_fmu

from hil.errors import ConfigError, HilError
from hil.plant.binding import Binding
from hil.plant.factory import bench_start_values, is_system_file
from hil.plant.mapping import Problem, default_binding, implicit_mapping, read_mapping, resolve
from hil.plant.model_description import (
    VariableInfo,
    binary_problem,
    fmu_file_problem,
    variables_of,
)
from hil.plant.probe import (
    Probe,
    damper_warnings,
    probe_plant,
    road_warnings,
    sensor_range_warnings,
)
from hil.plant.roles import missing_role_pairs
from hil.plant.system import SystemPlant, read_system
from hil.units import definitions_of

__all__ = ["PLANT_CHECKS", "PlantCheck", "Problem", "check_fmu", "describe_variables",
           "inspect_fmu", "plant_checks", "require_plant"]


def _binary_problems(path: Path, md: object) -> list[Problem]:
    problems = []
    for label, iface in (("co-simulation", md.coSimulation), ("model exchange",
                                                              md.modelExchange)):
        problem = None if iface is None else binary_problem(path, md, iface)
        if problem:
            problems.append(Problem(f"'{path.name}'", f"{problem} ({label})"))
    return problems


def _validation_problems(path: Path) -> list[Problem]:
    try:
        fmpy.read_model_description(str(path), validate=True, validate_model_structure=False)
        strict: list[str] = []
    except Exception as exc:  # fmpy's ValidationError carries a list, others a message
        strict = list(getattr(exc, "problems", None) or [str(exc)])
    found = [Problem(f"'{path.name}'", f"fmpy validation: {p}") for p in strict]
    for p in validate_fmu(str(path)):
        if p not in strict:
            found.append(Problem(f"'{path.name}'", f"fmpy validation: {p}", "warning"))
    return found


def inspect_fmu(path: str | Path) -> tuple[object | None, list[Problem]]:
    """The model description of one FMU file and the problems of the file itself."""
    path = Path(path)
    subject = f"'{path}'"
    problem = fmu_file_problem(path)
    if problem:
        return None, [Problem(subject, problem)]
    try:
        md = fmpy.read_model_description(str(path), validate=False)
    except Exception as exc:  # fmpy raises bare exceptions for broken descriptions
        return None, [Problem(subject, f"has an unreadable model description: {exc}",
                              cause=exc)]
    problems: list[Problem] = []
    if md.coSimulation is None and md.modelExchange is None:
        problems.append(Problem(subject, "offers neither co-simulation nor model exchange; "
                                "export it with one of them"))
    problems += _binary_problems(path, md)
    problems += _validation_problems(path)
    return md, problems


def describe_variables(variables: Mapping[str, VariableInfo]) -> str:
    """The inputs, outputs and parameters as a table (name, type, unit, start)."""
    lines = []
    for title, causes in (("inputs", ("input",)), ("outputs", ("output",)),
                          ("parameters", ("parameter",))):
        rows = [v for v in variables.values() if v.causality in causes]
        lines.append(f"{title} ({len(rows)}):")
        for v in rows:
            start = "" if v.start is None else str(v.start)
            desc = (v.description or "")[:48]
            lines.append(f"  {v.name:24s} {v.type:8s} {v.unit or '-':8s} {start:>12s}  {desc}")
    return "\n".join(lines)


def _binding_problems(variables: Mapping[str, VariableInfo], mapping: Path | None,
                      unit_defs: dict) -> tuple[Binding | None, set[str], list[Problem]]:
    """The binding, the roles the mapping names (bound or broken) and the problems."""
    if mapping is None:
        try:
            return default_binding(variables, unit_defs), set(), []
        except ConfigError:
            _b, problems = resolve(implicit_mapping(variables), variables, unit_defs)
            return None, set(), problems
    try:
        spec = read_mapping(mapping).completed(variables)
    except ConfigError as exc:
        return None, set(), [Problem(f"'{mapping}'", str(exc), cause=exc)]
    binding, problems = resolve(spec, variables, unit_defs)
    return binding, set(spec.inputs) | set(spec.outputs), problems


def _has_error(problems: list[Problem]) -> bool:
    return any(p.severity == "error" for p in problems)


def _describe_fmu(path: Path, out: list[str]) -> tuple[dict | None, dict, list[Problem]]:
    """The variables and units of one FMU file, and the problems of the file itself."""
    md, problems = inspect_fmu(path)
    if md is None:
        return None, {}, problems
    kinds = [k for k, i in (("co-simulation", md.coSimulation),
                            ("model exchange", md.modelExchange)) if i is not None]
    out.append(f"{path.name}: FMI {md.fmiVersion}, {', '.join(kinds)}, model '{md.modelName}'")
    return variables_of(md), definitions_of(md), problems


def _role_problems(binding: Binding, named: set[str], controller: str | None, sensors: str,
                   damper: str | None) -> list[Problem]:
    try:
        # a role the mapping names but that failed its check is reported once, above
        lines = [m for r, m in missing_role_pairs(binding, controller, sensors, damper)
                 if r not in named]
    except Exception as exc:  # an unknown controller name from the ecu package
        return [Problem("roles", f"cannot list the needs of controller '{controller}': {exc}",
                        cause=exc)]
    return [Problem("roles", m) for m in lines]


@dataclass
class PlantCheck:
    """The plant checks of a run or of ``hil-run check``, their findings and what they
    learned (the variables, the binding, the probe of the first values)."""

    path: Path
    mapping: Path | None
    controller: str | None
    sensors: str
    damper: str | None
    start_values: dict
    rate_hz: float
    out: list[str] = field(default_factory=list)
    problems: list[Problem] = field(default_factory=list)
    variables: dict | None = None
    unit_defs: dict = field(default_factory=dict)
    binding: Binding | None = None
    named: set[str] = field(default_factory=set)
    probe: Probe | None = None

    def first_error(self) -> Problem | None:
        """The first error found (the one a run stops at), or None."""
        return next((p for p in self.problems if p.severity == "error"), None)

    @property
    def warnings(self) -> list[str]:
        """The warnings as the run prints them (without subject)."""
        return [p.message for p in self.problems if p.severity == "warning"]


def _check_file(c: PlantCheck) -> None:
    """The file: a zip fmpy can extract, FMI 2.0 or 3.0, an interface, the binary, fmpy's
    validation (a system file: each of its FMUs, then its wiring)."""
    if is_system_file(c.path):
        c.variables, c.unit_defs, found = _check_system(c.path, c.out)
    else:
        c.variables, c.unit_defs, found = _describe_fmu(c.path, c.out)
    c.problems += found
    if c.variables is not None and not _has_error(c.problems):
        # a system lists its exposed variables and the parameters of its FMUs
        c.out.append(describe_variables({n: v for n, v in c.variables.items()
                                         if "." not in n or v.causality == "parameter"}))


def _check_mapping(c: PlantCheck) -> None:
    """Each mapped variable: present, its causality, type, variability and unit."""
    c.binding, c.named, found = _binding_problems(c.variables, c.mapping, c.unit_defs)
    c.problems += found
    if c.binding is not None:
        c.out += [f"note: {n}" for n in c.binding.notes]
        c.out.append("binding: " + ", ".join(f"{r} <- {b.name}" for r, b in
                                             {**c.binding.inputs,
                                              **c.binding.outputs}.items()))


def _check_roles(c: PlantCheck) -> None:
    """The roles the bench, the controller and the damper need."""
    c.problems += _role_problems(c.binding, c.named, c.controller, c.sensors, c.damper)


def _check_start(c: PlantCheck) -> None:
    """The binary loaded and initialised at the run's start values, one probe step; what it
    says first against what the Sensors frame carries and the ECU accepts (warnings)."""
    try:
        c.probe = probe_plant(c.path, c.mapping, c.start_values, 1.0 / c.rate_hz)
    except HilError as exc:
        c.problems.append(Problem(f"'{c.path}'", f"cannot be loaded and initialised: {exc}",
                                  cause=exc))
        return
    lines = (sensor_range_warnings(c.probe) + road_warnings(c.probe.binding)
             + damper_warnings(c.probe, c.damper or "passive", c.controller or "passive"))
    c.problems += [Problem("plant", line, "warning") for line in lines]


#: The plant checks in the order a run meets them; ``hil-run check`` and the run
#: (:func:`hil.run.plan_run`) walk the same list and stop after the first that finds an error.
PLANT_CHECKS: tuple[tuple[str, Callable[[PlantCheck], None]], ...] = (
    ("file", _check_file),
    ("mapping", _check_mapping),
    ("roles", _check_roles),
    ("start", _check_start),
)


def plant_checks(path: str | Path, mapping: str | Path | None = None,
                 controller: str | None = None, sensors: str = "estimated",
                 damper: str | None = None, start_values: Mapping[str, object] | None = None,
                 rate_hz: float = 1000.0) -> PlantCheck:
    """Walk :data:`PLANT_CHECKS` for the plant at ``path`` (an FMU or a system file) and the
    mapping, at ``start_values`` (default: the bench's for ``damper``) and the bench step
    1/``rate_hz`` [s], up to the first check that finds an error."""
    c = PlantCheck(Path(path), Path(mapping) if mapping else None, controller, sensors, damper,
                   dict(start_values if start_values is not None
                        else bench_start_values(damper or "passive", {})), rate_hz)
    for _name, step in PLANT_CHECKS:
        step(c)
        if _has_error(c.problems):
            break
    return c


def check_fmu(path: str | Path, mapping: str | Path | None = None,
              controller: str | None = None, sensors: str = "estimated",
              damper: str | None = None, out: list[str] | None = None) -> list[Problem]:
    """Every problem found with the plant at ``path`` (an FMU or a system file) and the
    mapping, in the order a run meets them (:data:`PLANT_CHECKS`); ``out`` receives the
    variable listing and notes."""
    c = plant_checks(path, mapping, controller, sensors, damper)
    if out is not None:
        out += c.out
    return c.problems


#: Errors of the check that stops a run named in its one line (the first one first).
_ERRORS_SAID = 3


def require_plant(path: str | Path, mapping: str | Path | None, controller: str,
                  sensors: str, damper: str, start_values: Mapping[str, object],
                  rate_hz: float) -> PlantCheck:
    """The checks of a run: :func:`plant_checks`, ConfigError (one line) at the first error."""
    c = plant_checks(path, mapping, controller, sensors, damper, start_values, rate_hz)
    errors = [f"{p.subject}: {p.message}" for p in c.problems if p.severity == "error"]
    if errors:
        more = (f" (and {len(errors) - _ERRORS_SAID} more: hil-run check {path} lists them)"
                if len(errors) > _ERRORS_SAID else "")
        raise ConfigError("; ".join(errors[:_ERRORS_SAID]) + more)
    return c


def _check_system(path: Path, out: list[str]):
    try:
        spec = read_system(path)
    except ConfigError as exc:
        return None, {}, [Problem(f"'{path}'", str(exc), cause=exc)]
    problems: list[Problem] = []
    for comp in spec.fmus:
        md, found = inspect_fmu(comp.path)
        problems += [Problem(f"FMU '{comp.name}' {p.subject}", p.message, p.severity)
                     for p in found]
        if md is not None:
            out.append(f"FMU '{comp.name}': {comp.path.name}, FMI {md.fmiVersion}")
    if any(p.severity == "error" for p in problems):
        return None, {}, problems
    try:
        with SystemPlant(path, instance_name="check") as plant:
            variables = dict(plant.variables)
            unit_defs = plant.unit_definitions
            out.append(f"system: {len(spec.fmus)} FMUs, {len(plant.connections)} connections, "
                       f"{plant.algorithm} master")
    except HilError as exc:
        return None, {}, problems + [Problem(f"'{path}'", str(exc), cause=exc)]
    return variables, unit_defs, problems
