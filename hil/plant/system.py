"""A plant made of several FMUs wired together, stepped by a fixed-step master.

The system is described by a small TOML file (format in docs/third-party-fmu.md)::

    [system]
    algorithm = "gauss-seidel"          # or "jacobi"
    order = ["vehicle", "damper"]        # stepping order (default: as listed below)
    connections = [
        "vehicle.defl -> damper.defl",
        "vehicle.defl_vel -> damper.defl_vel",
        "damper.damper_force -> vehicle.F_damper",
    ]

    [fmus.vehicle]
    path = "vehicle.fmu"                 # relative to this file
    parameters = { BodyMass = 317.5 }
    [fmus.damper]
    path = "builtin:mr_damper_rig"       # one of our FMUs (plant_fmu.fmu_path)
    fmi = 2                              # FMI version of a built-in FMU (2 or 3)
    # max_step = 1e-4                    # RK4 sub-step if the FMU is Model Exchange [s]

    [inputs]                             # the system's inputs: name = "fmu.variable"
    zr = "vehicle.zr"
    current = "damper.current"
    [outputs]
    body_acc = "vehicle.body_acc"
    damper_force = "damper.damper_force"

Master algorithm: fixed communication step h (the bench's step, one ``do_step`` per tick),
inputs held constant over the step (zero-order hold), no iteration, no step rejection.
**Gauss-Seidel** (default): the FMUs are stepped one after the other in ``order``; before
its step, an FMU's inputs fed by FMUs stepped earlier in the same tick are set from their
outputs at t + h, the others keep the values of t. **Jacobi**: every FMU steps from t to
t + h with the inputs of t. In both, after the step (and after initialisation) every
connection is propagated once in ``order``, so that outputs read at t + h are consistent
with the inputs at t + h: an FMU with direct feedthrough (the MR damper's force depends on
the piston velocity; a vehicle's accelerations on its force input) then reports values of
its state and inputs at the same instant. Connection values that are NaN or Inf stop the
run (PlantDiverged).

Every variable of every FMU is also reachable as ``"fmu.variable"`` (start values,
``--set damper.I_max=3``); connections convert declared units (mm -> m) automatically.
"""

from __future__ import annotations

import contextlib
import difflib
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import plant_fmu
from hil.errors import ConfigError, FmuError, PlantDiverged
from hil.plant.mapping import parameter_in_fmu_units, read_toml
from hil.plant.model_description import VariableInfo
from hil.plant.single import open_fmu
from hil.units import Unit, compatible, definitions_of, parse_unit, quantity

ALGORITHMS = ("gauss-seidel", "jacobi")
BUILTIN_PREFIX = "builtin:"


@dataclass(frozen=True)
class Component:
    """One FMU of a system."""

    name: str
    path: Path
    parameters: dict[str, object] = field(default_factory=dict)
    max_step: float | None = None  # RK4 sub-step of a Model Exchange FMU [s]


def parameters_in_fmu_units(where: str, comp: Component, variables: Mapping[str, object],
                            defs: dict[str, Unit]) -> dict[str, object]:
    """``comp``'s parameters, those given as text with a unit (``"20 kN/m"``) in the units
    its FMU declares; ConfigError (one line, starting with ``where``) when one cannot be."""
    values = dict(comp.parameters)
    for name, value in comp.parameters.items():
        if isinstance(value, str) and name in variables:
            values[name], problem = parameter_in_fmu_units(name, value, variables[name], defs)
            if problem is not None:
                raise ConfigError(f"{where}: [fmus.{comp.name}] parameters: {problem.subject}: "
                                  f"{problem.message}")
    return values


@dataclass(frozen=True)
class Connection:
    """``dst = scale * src`` each communication step (scale includes the unit factor)."""

    src: str
    src_var: str
    dst: str
    dst_var: str
    scale: float = 1.0

    def __str__(self) -> str:
        return f"{self.src}.{self.src_var} -> {self.dst}.{self.dst_var}"


@dataclass
class SystemSpec:
    """A parsed system file."""

    path: Path
    fmus: list[Component]
    connections: list[Connection]
    inputs: dict[str, tuple[str, str]]
    outputs: dict[str, tuple[str, str]]
    algorithm: str = "gauss-seidel"
    order: list[str] = field(default_factory=list)


def _resolve_path(text: str, base: Path, fmi: int) -> Path:
    if text.startswith(BUILTIN_PREFIX):
        model = text[len(BUILTIN_PREFIX):]
        if model not in plant_fmu.MODELS:
            raise ConfigError(f"unknown built-in FMU '{model}'; choose one of "
                              f"{', '.join(plant_fmu.MODELS)}")
        return plant_fmu.fmu_path(model, fmi)
    p = Path(text).expanduser()
    return p if p.is_absolute() else base / p


def _split(ref: object, where: str, names: Sequence[str]) -> tuple[str, str]:
    if not isinstance(ref, str) or "." not in ref:
        raise ConfigError(f"{where}: '{ref}' must be \"fmu.variable\"")
    comp, var = ref.split(".", 1)
    if comp not in names:
        raise ConfigError(f"{where}: no FMU named '{comp}' (FMUs: {', '.join(names)})")
    return comp, var.strip()


def _connection(item: object, where: str, names: Sequence[str]) -> Connection:
    scale = 1.0
    if isinstance(item, str):
        left, arrow, right = item.partition("->")
        if not arrow:
            raise ConfigError(f"{where}: '{item}' must read \"a.output -> b.input\"")
    elif isinstance(item, dict) and {"from", "to"} <= set(item):
        left, right = item["from"], item["to"]
        scale = float(item.get("scale", 1.0))
    else:
        raise ConfigError(f"{where}: give \"a.output -> b.input\" or "
                          "{ from = \"a.output\", to = \"b.input\", scale = 1.0 }")
    src, src_var = _split(str(left).strip(), where, names)
    dst, dst_var = _split(str(right).strip(), where, names)
    if src == dst:
        raise ConfigError(f"{where}: '{item}' connects {src} to itself")
    return Connection(src, src_var, dst, dst_var, scale)


def read_system(path: str | Path) -> SystemSpec:
    """Parse a system file; ConfigError naming the file and the entry on a malformed one."""
    path = Path(path)
    data = read_toml(path, "system file")
    where = f"system file '{path}'"
    extra = set(data) - {"system", "fmus", "inputs", "outputs"}
    if extra:
        raise ConfigError(f"{where}: unknown section(s) {', '.join(sorted(extra))}; use "
                          "[system], [fmus.NAME], [inputs], [outputs]")
    fmus_t = data.get("fmus")
    if not isinstance(fmus_t, dict) or not fmus_t:
        raise ConfigError(f"{where}: no FMUs; add [fmus.NAME] tables with path = \"...\"")
    sysd = data.get("system", {})
    algorithm = str(sysd.get("algorithm", "gauss-seidel")).lower().replace("_", "-")
    if algorithm not in ALGORITHMS:
        raise ConfigError(f"{where}: algorithm '{algorithm}' is not one of "
                          f"{', '.join(ALGORITHMS)}")
    fmus = []
    for name, t in fmus_t.items():
        if "." in name:
            raise ConfigError(f"{where}: FMU name '{name}' must not contain a dot")
        if not isinstance(t, dict) or not isinstance(t.get("path"), str):
            raise ConfigError(f"{where}: [fmus.{name}] needs path = \"file.fmu\"")
        params = t.get("parameters", {})
        if not isinstance(params, dict):
            raise ConfigError(f"{where}: [fmus.{name}] parameters must be a table")
        unknown = set(t) - {"path", "fmi", "parameters", "max_step"}
        if unknown:
            raise ConfigError(f"{where}: [fmus.{name}] has unknown key(s) "
                              f"{', '.join(sorted(unknown))}; use path, fmi, parameters, "
                              "max_step")
        max_step = t.get("max_step")
        if max_step is not None:
            max_step = quantity(max_step, "s", f"{where}: [fmus.{name}] max_step")
            if not max_step > 0:
                raise ConfigError(f"{where}: [fmus.{name}] max_step must be > 0 s")
        fmus.append(Component(name, _resolve_path(t["path"], path.parent, int(t.get("fmi", 2))),
                              dict(params), max_step))
    names = [c.name for c in fmus]
    order = list(sysd.get("order", names))
    if sorted(order) != sorted(names):
        raise ConfigError(f"{where}: order {order} must list each FMU once: {', '.join(names)}")
    conns = [_connection(c, f"{where} connection {i + 1}", names)
             for i, c in enumerate(sysd.get("connections", []))]
    dsts = [(c.dst, c.dst_var) for c in conns]
    dup = {f"{d}.{v}" for d, v in dsts if dsts.count((d, v)) > 1}
    if dup:
        raise ConfigError(f"{where}: input(s) {', '.join(sorted(dup))} connected twice")
    exposed = {}
    for section in ("inputs", "outputs"):
        t = data.get(section, {})
        if not isinstance(t, dict):
            raise ConfigError(f"{where}: [{section}] must be a table of name = \"fmu.var\"")
        exposed[section] = {k: _split(v, f"{where} [{section}] {k}", names)
                            for k, v in t.items()}
    return SystemSpec(path, fmus, conns, exposed["inputs"], exposed["outputs"], algorithm,
                      order)


class SystemPlant:
    """Several FMUs stepped together as one plant; the interface of FmuPlant.

    ``variables`` holds the exposed inputs and outputs under their system names and every
    component variable as ``"fmu.variable"``.
    """

    def __init__(self, path: str | Path, instance_name: str = "plant"):
        self.spec = read_system(path)
        self.path = Path(path)
        self.algorithm = self.spec.algorithm
        self.components: dict[str, object] = {}
        try:
            for comp in self.spec.fmus:
                self.components[comp.name] = open_fmu(comp.path, f"{instance_name}.{comp.name}",
                                                      comp.max_step)
            self.spec.fmus = [self._in_fmu_units(c) for c in self.spec.fmus]
            self.connections = self._check_wiring()
            self.variables, self._where = self._build_variables()
        except BaseException:
            self.close()
            raise
        self.unit_definitions: dict[str, Unit] = {}
        for p in self.components.values():
            md = getattr(p, "model_description", None)
            if md is not None:
                self.unit_definitions.update(definitions_of(md))
        self.messages = []
        self._steppers: list[tuple[str, object, list]] = []  # (name, plant, feeds)

    def _in_fmu_units(self, comp: Component) -> Component:
        """``comp`` with its parameters given as text with a unit in its FMU's units."""
        plant = self.components[comp.name]
        md = getattr(plant, "model_description", None)
        return replace(comp, parameters=parameters_in_fmu_units(
            f"system file '{self.path}'", comp, plant.variables,
            definitions_of(md) if md is not None else {}))

    # -- wiring ----------------------------------------------------------------------------
    def _info(self, comp: str, var: str, where: str) -> VariableInfo:
        plant = self.components[comp]
        if var not in plant.variables:
            close = difflib.get_close_matches(var, plant.variables, n=3)
            hint = f"; did you mean {', '.join(close)}?" if close else ""
            raise ConfigError(f"system file '{self.spec.path}': {where}: FMU '{comp}' has no "
                              f"variable '{var}'{hint}")
        return plant.variables[var]

    def _check_wiring(self) -> list[Connection]:
        """Every connection checked; all the wiring errors at once in one ConfigError."""
        checked, errors = [], []
        for c in self.spec.connections:
            try:
                checked.append(self._check_connection(c))
            except ConfigError as exc:
                errors.append(str(exc).replace(f"system file '{self.spec.path}': ", ""))
        if errors:
            raise ConfigError(f"system file '{self.spec.path}': {len(errors)} wiring "
                              f"error(s): " + "; ".join(errors))
        return checked

    def _check_connection(self, c: Connection) -> Connection:
        where = f"connection {c}"
        s = self._info(c.src, c.src_var, where)
        d = self._info(c.dst, c.dst_var, where)
        base = f"system file '{self.spec.path}': {where}:"
        if s.causality not in ("output", "local"):
            raise ConfigError(f"{base} '{c.src}.{c.src_var}' has causality {s.causality}; "
                              "a connection starts at an output")
        if d.causality != "input":
            raise ConfigError(f"{base} '{c.dst}.{c.dst_var}' has causality {d.causality}; "
                              "a connection ends at an input")
        for v, label in ((s, c.src), (d, c.dst)):
            if v.type not in ("Real", "Float64"):
                raise ConfigError(f"{base} '{label}.{v.name}' is {v.type}; the master "
                                  "connects Real (Float64) variables only")
        k = 1.0
        if s.unit and d.unit:
            try:
                us = parse_unit(s.unit, definitions_of(self.components[c.src]
                                                       .model_description))
                ud = parse_unit(d.unit, definitions_of(self.components[c.dst]
                                                       .model_description))
            except ConfigError:
                us = ud = None
            if us and ud:
                if not compatible(us, ud):
                    raise ConfigError(f"{base} {c.src}.{c.src_var} is in {us.name} but "
                                      f"{c.dst}.{c.dst_var} is in {ud.name}; connect "
                                      "variables of the same quantity")
                k = us.factor / ud.factor
        return replace(c, scale=c.scale * k)

    def _build_variables(self) -> tuple[dict[str, VariableInfo], dict[str, tuple[str, str]]]:
        variables: dict[str, VariableInfo] = {}
        where: dict[str, tuple[str, str]] = {}
        connected = {(c.dst, c.dst_var) for c in self.connections}
        for section, causality in (("inputs", "input"), ("outputs", "output")):
            for name, (comp, var) in getattr(self.spec, section).items():
                info = self._info(comp, var, f"[{section}] {name}")
                if causality == "input" and info.causality != "input":
                    raise ConfigError(f"system file '{self.spec.path}': [inputs] {name}: "
                                      f"'{comp}.{var}' has causality {info.causality}; expose "
                                      "an input")
                if causality == "input" and (comp, var) in connected:
                    raise ConfigError(f"system file '{self.spec.path}': [inputs] {name}: "
                                      f"'{comp}.{var}' is already driven by a connection")
                variables[name] = replace(info, name=name, value_reference=len(variables),
                                          causality=causality)
                where[name] = (comp, var)
        for comp, plant in self.components.items():
            for var, info in plant.variables.items():
                q = f"{comp}.{var}"
                variables[q] = replace(info, name=q, value_reference=len(variables))
                where[q] = (comp, var)
        return variables, where

    def _locate(self, name: str) -> tuple[str, str]:
        try:
            return self._where[name]
        except KeyError:
            close = difflib.get_close_matches(name, self.variables, n=3)
            hint = f"; did you mean {', '.join(close)}?" if close else ""
            raise ConfigError(f"the system '{self.path.name}' has no variable '{name}'"
                              f"{hint}") from None

    # -- life cycle ------------------------------------------------------------------------
    def initialize(self, start_time: float = 0.0, start_values: Mapping[str, object] | None = None,
                   stop_time: float | None = None) -> None:
        """Initialise every FMU (file parameters, then ``start_values``), then propagate."""
        per: dict[str, dict[str, object]] = {c.name: dict(c.parameters) for c in self.spec.fmus}
        for name, value in (start_values or {}).items():
            comp, var = self._locate(name)
            per[comp][var] = value
        for name in self.spec.order:
            plant = self.components[name]
            self._call(name, lambda p=plant, n=name: p.initialize(start_time, per[n], stop_time))
        self._prepare()
        self._feed_all()

    def _prepare(self) -> None:
        """Readers and writers of each FMU's connected inputs, in stepping order."""
        self._steppers = []
        for i, name in enumerate(self.spec.order):
            feeds = []
            for j, src in enumerate(self.spec.order):
                conns = [c for c in self.connections if c.dst == name and c.src == src]
                if not conns:
                    continue
                read = self.components[src].real_reader([c.src_var for c in conns])
                write = self.components[name].real_writer([c.dst_var for c in conns])
                feeds.append((j < i, src, read, write, conns))
            self._steppers.append((name, self.components[name], feeds))

    def _feed(self, name: str, feeds: list, earlier_only: bool = False) -> None:
        """Set ``name``'s connected inputs from its sources' present outputs."""
        for earlier, src, read, write, conns in feeds:
            if earlier_only and not earlier:
                continue
            vals = self._call(src, read)
            out = [c.scale * v for c, v in zip(conns, vals, strict=True)]
            if not math.isfinite(sum(out)):
                bad = next(c for c, v in zip(conns, out, strict=True) if not math.isfinite(v))
                raise PlantDiverged(f"connection {bad} carries {vals[conns.index(bad)]}; the "
                                    f"FMU '{bad.src}' diverged")
            self._call(name, lambda w=write, o=out: w(o))

    def _feed_all(self) -> None:
        for name, _plant, feeds in self._steppers:
            self._feed(name, feeds)

    @staticmethod
    def _call(name: str, fn: Callable):
        """Run ``fn()``, naming the FMU ``name`` in the errors it raises."""
        try:
            return fn()
        except FmuError as exc:
            raise type(exc)(f"FMU '{name}': {exc}") from exc

    def do_step(self, t: float, h: float) -> None:
        """Advance every FMU from ``t`` by ``h`` [s] (see the module docstring)."""
        if self.algorithm == "jacobi":
            for name, plant, _feeds in self._steppers:
                self._step(name, plant, t, h)
        else:
            for name, plant, feeds in self._steppers:
                self._feed(name, feeds, earlier_only=True)
                self._step(name, plant, t, h)
        self._feed_all()

    @staticmethod
    def _step(name: str, plant: object, t: float, h: float) -> None:
        try:
            plant.do_step(t, h)
        except FmuError as exc:
            raise type(exc)(f"FMU '{name}': {exc}") from exc

    def close(self) -> None:
        """Close every FMU (safe after a failure)."""
        for plant in self.components.values():
            with contextlib.suppress(Exception):
                plant.close()

    def __enter__(self) -> SystemPlant:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # -- variables -------------------------------------------------------------------------
    def names(self, causality: str) -> list[str]:
        """Exposed variables of one causality (input, output)."""
        return [n for n, v in self.variables.items() if v.causality == causality and "." not in n]

    def _grouped(self, names: Sequence[str]) -> list[tuple[str, list[int], list[str]]]:
        groups: dict[str, tuple[list[int], list[str]]] = {}
        for i, n in enumerate(names):
            comp, var = self._locate(n)
            idx, vs = groups.setdefault(comp, ([], []))
            idx.append(i)
            vs.append(var)
        return [(c, idx, vs) for c, (idx, vs) in groups.items()]

    def real_writer(self, names: Sequence[str]) -> Callable[[Sequence[float]], None]:
        """Return ``write(values)`` setting the named real variables (one call per FMU)."""
        parts = [(c, idx, self.components[c].real_writer(vs))
                 for c, idx, vs in self._grouped(names)]

        def write(values: Sequence[float]) -> None:
            for comp, idx, w in parts:
                try:
                    w([values[i] for i in idx])
                except FmuError as exc:
                    raise type(exc)(f"FMU '{comp}': {exc}") from exc

        return write

    def real_reader(self, names: Sequence[str]) -> Callable[[], list[float]]:
        """Return ``read() -> list`` of the named real variables (one call per FMU)."""
        parts = [(c, idx, self.components[c].real_reader(vs))
                 for c, idx, vs in self._grouped(names)]
        n = len(names)

        def read() -> list[float]:
            out = [0.0] * n
            for comp, idx, r in parts:
                try:
                    vals = r()
                except FmuError as exc:
                    raise type(exc)(f"FMU '{comp}': {exc}") from exc
                for i, v in zip(idx, vals, strict=True):
                    out[i] = v
            return out

        return read

    def get(self, names: Sequence[str]) -> dict[str, float]:
        """Read real variables by name (convenience, not for the real-time tick)."""
        names = list(names)
        return dict(zip(names, self.real_reader(names)(), strict=True))
