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

import zipfile
from collections.abc import Mapping
from pathlib import Path

import fmpy
from fmpy.validation import validate_fmu

from hil.errors import ConfigError, HilError
from hil.plant.binding import Binding
from hil.plant.factory import bench_start_values, is_system_file
from hil.plant.mapping import Problem, default_binding, implicit_mapping, read_mapping, resolve
from hil.plant.model_description import VariableInfo, fmu_file_problem, variables_of
from hil.plant.probe import damper_warnings, probe_plant, road_warnings, sensor_range_warnings
from hil.plant.roles import missing_role_pairs
from hil.plant.system import SystemPlant, read_system
from hil.plant.units import definitions_of

__all__ = ["Problem", "check_fmu", "describe_variables", "inspect_fmu"]


def _binary_problems(path: Path, md: object) -> list[Problem]:
    v3 = md.fmiVersion.startswith("3.")
    platform = fmpy.platform_tuple if v3 else fmpy.platform
    ext = {"darwin64": ".dylib", "win64": ".dll", "win32": ".dll"}.get(fmpy.platform, ".so")
    with zipfile.ZipFile(path) as zf:
        files = set(zf.namelist())
    problems = []
    for label, iface in (("co-simulation", md.coSimulation), ("model exchange",
                                                              md.modelExchange)):
        if iface is None:
            continue
        want = f"binaries/{platform}/{iface.modelIdentifier}{ext}"
        if want not in files:
            have = sorted({f.split("/")[1] for f in files
                           if f.startswith("binaries/") and f.count("/") >= 2})
            problems.append(Problem(
                f"'{path.name}'", f"has no binary for this platform ({want} is missing; it has "
                f"{', '.join(have) or 'no binaries'}); re-export the FMU for {platform} "
                f"({label})"))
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
        return None, [Problem(subject, f"has an unreadable model description: {exc}")]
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
        return None, set(), [Problem(f"'{mapping}'", str(exc))]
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
        lines = [f"cannot list the needs of controller '{controller}': {exc}"]
    return [Problem("roles", m) for m in lines]


def _probe_problems(path: Path, mapping: Path | None, controller: str | None,
                    damper: str | None) -> list[Problem]:
    """Load the binary and initialise it as a run would; warnings of what it says first."""
    try:
        probe = probe_plant(path, mapping, bench_start_values(damper or "passive", {}))
    except HilError as exc:
        return [Problem(f"'{path.name}'", f"cannot be loaded and initialised: {exc}")]
    lines = (sensor_range_warnings(probe) + road_warnings(probe.binding)
             + damper_warnings(probe, damper or "passive", controller or "passive"))
    return [Problem("plant", line, "warning") for line in lines]


def check_fmu(path: str | Path, mapping: str | Path | None = None,
              controller: str | None = None, sensors: str = "estimated",
              damper: str | None = None, out: list[str] | None = None) -> list[Problem]:
    """Every problem found with the plant at ``path`` (an FMU or a system file) and the
    mapping, in the order a run meets them: the file, its FMI version and binary, the
    mapping, the roles, then the binary loaded and initialised; ``out`` receives the
    variable listing and notes."""
    path = Path(path)
    mapping = Path(mapping) if mapping else None
    out = out if out is not None else []
    if is_system_file(path):
        variables, unit_defs, problems = _check_system(path, out)
    else:
        variables, unit_defs, problems = _describe_fmu(path, out)
    if variables is None or _has_error(problems):
        return problems
    # a system lists its exposed variables and the parameters of its FMUs
    out.append(describe_variables({n: v for n, v in variables.items()
                                   if "." not in n or v.causality == "parameter"}))
    binding, named, found = _binding_problems(variables, mapping, unit_defs)
    problems += found
    if binding is None:
        return problems
    out += [f"note: {n}" for n in binding.notes]
    out.append("binding: " + ", ".join(f"{r} <- {b.name}" for r, b in
                                       {**binding.inputs, **binding.outputs}.items()))
    problems += _role_problems(binding, named, controller, sensors, damper)
    if not _has_error(problems):
        problems += _probe_problems(path, mapping, controller, damper)
    return problems


def _check_system(path: Path, out: list[str]):
    try:
        spec = read_system(path)
    except ConfigError as exc:
        return None, {}, [Problem(f"'{path}'", str(exc))]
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
        return None, {}, problems + [Problem(f"'{path}'", str(exc))]
    return variables, unit_defs, problems
