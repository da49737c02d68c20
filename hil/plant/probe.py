"""Probe a plant before a run: load its binary, apply the start values, read its first
outputs, and compare what it declares and first says with what the Sensors frame can carry.

A plant whose binary will not load (a missing shared library), whose start values it
rejects, or whose outputs are NaN at the start fails here, before a run folder or a baseline
exists; a range the DBC cannot carry is a warning (the run saturates such values and counts
them).
"""

from __future__ import annotations

import difflib
import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from can_protocol import load_database
from can_protocol.signals import SENSOR_SIGNALS
from ecu.plausibility import SensorLimits
from hil.errors import ConfigError, FmuError
from hil.plant.binding import Binding
from hil.plant.factory import BENCH_START_VALUES, DAMPERS, opened_plant, start_values_for
from hil.plant.mapping import REAL_TYPES

DAMPER_MODE = BENCH_START_VALUES[0]
INTEGER_TYPES = ("Integer", "Int32", "Int64", "UInt32", "Enumeration")
#: The range the ECU accepts (its defaults: what ``ecu-run`` and the offline ECU use).
ECU_LIMITS = SensorLimits()


@dataclass
class Probe:
    """What a plant says at the start: its first outputs by role (SI), after initialisation
    and after one probe step, and the notes."""

    outputs: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    variables: dict = field(default_factory=dict)
    binding: Binding | None = None
    #: FMU name -> damper_mode it runs with, for the built-in cars inside a system
    system_damper_modes: dict[str, int] = field(default_factory=dict)
    #: the outputs after one step of h from t = 0 with the inputs at their start values
    #: (empty: not stepped, or the step failed: ``step_error``)
    stepped: dict[str, float] = field(default_factory=dict)
    step_error: str | None = None


def probe_plant(fmu: Path, mapping: Path | None, start_values: Mapping[str, object],
                h: float | None = None) -> Probe:
    """Instantiate and initialise the plant once; its first outputs, and with ``h`` [s] the
    outputs after one step of h (some plants compute their outputs only in a step).
    ConfigError (one line) when it cannot be loaded or initialised with these start
    values."""
    with opened_plant(fmu, mapping, instance_name="probe") as (plant, binding):
        values = {**binding.parameters, **start_values_for(plant, start_values, binding.notes)}
        check_start_values(plant.variables, values)
        try:
            plant.initialize(0.0, values)
        except FmuError as exc:
            raise ConfigError(f"the plant rejects its start values: {exc}") from exc
        read = _role_reader(plant, binding)
        outputs = read()
        stepped, step_error = {}, None
        if h is not None:
            try:
                plant.do_step(0.0, h)
                stepped = read()
            except FmuError as exc:  # the run stops there too, cleanly: said, not refused
                step_error = str(exc)
        variables = dict(plant.variables)
        modes = _system_damper_modes(plant, start_values)
    bad = [r for r, v in outputs.items() if not math.isfinite(v)]
    if bad:
        raise ConfigError(f"the plant's first output(s) {', '.join(bad)} are not finite "
                          "after initialisation; check its start values")
    return Probe(outputs, list(binding.notes), variables, binding, modes, stepped, step_error)


def _role_reader(plant: object, binding: Binding) -> Callable[[], dict[str, float]]:
    """A reader of the plant's bound outputs by role, in the bench's units."""
    roles = list(binding.outputs)
    raw = plant.real_reader([binding.outputs[r].name for r in roles])

    def read() -> dict[str, float]:
        return {r: binding.outputs[r].scale * v + binding.outputs[r].offset
                for r, v in zip(roles, raw(), strict=True)}
    return read


def check_start_values(variables: Mapping, values: Mapping[str, object]) -> None:
    """ConfigError (one line) for a start value whose variable is missing or whose type does
    not take it, e.g. ``--set mu=abc`` for a Real."""
    for name, value in values.items():
        info = variables.get(name)
        if info is None:
            close = difflib.get_close_matches(name, list(variables), n=3)
            hint = f"; did you mean {', '.join(close)}?" if close else ""
            raise ConfigError(f"--set {name}: the plant has no variable '{name}'{hint}")
        numeric = info.type in REAL_TYPES or info.type in INTEGER_TYPES
        if numeric and isinstance(value, str | bool):
            raise ConfigError(f"--set {name}={value}: '{name}' is {info.type}"
                              f"{f' [{info.unit}]' if info.unit else ''}; give a number")
        if info.type in INTEGER_TYPES and isinstance(value, float) and not value.is_integer():
            raise ConfigError(f"--set {name}={value}: '{name}' is {info.type}; give a whole "
                              "number")


def _system_damper_modes(plant: object, start_values: Mapping[str, object]) -> dict[str, int]:
    """The damper_mode of every FMU of a system that has one: the system file's value,
    else ``--set NAME.damper_mode``, else the FMU's start value."""
    spec = getattr(plant, "spec", None)
    out: dict[str, int] = {}
    for comp in getattr(spec, "fmus", []):
        name = f"{comp.name}.{DAMPER_MODE}"
        if name in plant.variables:
            value = start_values.get(name, comp.parameters.get(DAMPER_MODE,
                                                              plant.variables[name].start))
            out[comp.name] = int(float(value or 0))
    return out


@functools.cache
def _dbc_ranges() -> dict[str, tuple[float, float]]:
    """The Sensors signals' ranges in the shipped DBC, parsed once per process (a sweep
    worker would parse it for every run: about 10 ms)."""
    msg = load_database().get_message_by_name("Sensors")
    return {s.name: (float(s.minimum), float(s.maximum)) for s in msg.signals
            if s.name in SENSOR_SIGNALS}


@functools.cache
def _dbc_units() -> dict[str, str]:
    """The Sensors signals' units in the shipped DBC."""
    msg = load_database().get_message_by_name("Sensors")
    return {s.name: s.unit or "" for s in msg.signals if s.name in SENSOR_SIGNALS}


def _declared_range(binding: Binding, variables: Mapping, role: str
                    ) -> tuple[float | None, float | None]:
    vb = binding.outputs[role]
    info = variables.get(vb.name)
    ends = [getattr(info, "minimum", None), getattr(info, "maximum", None)]
    conv = [None if e is None else vb.scale * e + vb.offset for e in ends]
    if vb.scale < 0:
        conv.reverse()
    return conv[0], conv[1]


def sensor_range_warnings(probe: Probe) -> list[str]:
    """One line per sensor role whose declared range exceeds what the DBC's Sensors frame
    carries (such values are saturated in a run and counted), and per role whose first
    value (after initialisation, then after the probe step) the frame saturates or the ECU
    refuses as implausible (:class:`ecu.plausibility.SensorLimits`)."""
    out = []
    ranges = _dbc_ranges()
    binding = probe.binding or Binding()
    for role in SENSOR_SIGNALS:
        if role not in binding.outputs:
            continue
        lo, hi = ranges[role]
        d_lo, d_hi = _declared_range(binding, probe.variables, role)
        if (d_lo is not None and d_lo < lo) or (d_hi is not None and d_hi > hi):
            out.append(f"{role}: the FMU declares [{d_lo}, {d_hi}] but the Sensors frame "
                       f"carries [{lo:g}, {hi:g}]; values beyond it are saturated and counted")
        for when, values in (("first value", probe.outputs),
                             ("value after one step", probe.stepped)):
            line = first_value_warning(role, values.get(role), when)
            if line:
                out.append(line)
                break
    if probe.step_error:
        out.append(f"the plant's first step fails ({probe.step_error}): a run stops at "
                   "t = 0")
    return out


def first_value_warning(role: str, value: float | None, when: str = "first value"
                        ) -> str | None:
    """What becomes of the sensor value ``value`` [SI] of ``role``: saturated to the DBC's
    range, refused by the ECU as implausible, both, or (None) neither."""
    if value is None or not math.isfinite(value):
        return None
    lo, hi = _dbc_ranges()[role]
    sent = min(max(value, lo), hi)
    limit = ECU_LIMITS.limit(role)
    saturated, refused = sent != value, abs(sent) > limit
    if not (saturated or refused):
        return None
    unit = _dbc_units()[role]
    parts = []
    if saturated:
        parts.append(f"the Sensors frame's [{lo:g}, {hi:g}] (saturated to it and counted)")
    if refused:
        parts.append(f"the range the ECU accepts, +-{limit:g} {unit} (ecu/plausibility.py: "
                     "it refuses such frames as implausible and does not answer them)")
    return f"{role}: the {when} {value:g} {unit} is outside " + " and ".join(parts)


def damper_warnings(probe: Probe, damper: str, controller: str) -> list[str]:
    """A built-in car inside a system that keeps its passive damper while the run says a
    controller drives an ideal or MR damper."""
    if damper == "passive" or controller == "passive":
        return []
    return [f"FMU '{name}' of the system runs damper_mode 0 (its own passive damper): the "
            f"{controller} controller does not act on it (set {name}.damper_mode in the "
            "system file, e.g. 3 for an external damper FMU)"
            for name, mode in probe.system_damper_modes.items() if mode == DAMPERS["passive"]]


def road_warnings(binding: Binding) -> list[str]:
    """The road does not reach a plant whose road input is unbound."""
    if "zr" in binding.inputs:
        return []
    return ["the plant binds no road input zr: the road does not reach it (map zr in the "
            "mapping file's [inputs])"]
