"""Open the plant of a run and its role binding; read its parameters without running it.

The plant is one FMU (ours or a third party's; co-simulation, or Model Exchange integrated
by the bench, see :mod:`hil.plant.model_exchange`) or several FMUs wired by a system file
(``.toml``, see :mod:`hil.plant.system`): the kinds of :data:`PLANT_KINDS`. The binding comes
from a mapping file (:mod:`hil.plant.mapping`) or, without one, from the built-in names.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterable, Iterator, Mapping
from pathlib import Path

import plant_fmu
from hil.plant.binding import Binding
from hil.plant.dampers import DAMPERS
from hil.plant.fmu import FmuPlant
from hil.plant.mapping import default_binding, load_binding
from hil.plant.model_description import read_model_description, variables_of
from hil.plant.model_exchange import MePlant
from hil.plant.reuse import active_pool, pool_key
from hil.plant.single import fmu_kind, open_fmu
from hil.plant.system import SystemPlant, parameters_in_fmu_units, read_system
from hil.units import Unit, definitions_of

#: The kinds of plant, by what the path names: how each is opened.
PLANT_KINDS: dict[str, Callable[..., object]] = {
    "co-simulation": FmuPlant,
    "model-exchange": MePlant,
    "system": SystemPlant,
}
#: Start values the bench itself sets, dropped (with a note) when the plant lacks them.
BENCH_START_VALUES = ("damper_mode",)
#: Vehicle parameters the ECU must know, as the FMU names them.
PARAMETER_NAMES = ("ms", "mu", "ks", "ku", "c_passive", "c_min", "c_max", "I_max")


def default_fmu(fmi_version: int = 2) -> Path:
    """The embedded quarter-car FMU (built from source on first use)."""
    return plant_fmu.fmu_path("quarter_car", fmi_version)


def is_system_file(path: str | Path) -> bool:
    """Whether ``path`` names a system description (several FMUs) rather than an FMU."""
    return Path(path).suffix.lower() == ".toml"


def plant_kind(path: str | Path) -> str:
    """The key of :data:`PLANT_KINDS` for ``path``."""
    return "system" if is_system_file(path) else fmu_kind(path)


def unit_definitions(plant: object) -> dict[str, Unit]:
    """The units the plant's FMU(s) define with a BaseUnit."""
    defs = getattr(plant, "unit_definitions", None)
    if defs is not None:
        return defs
    md = getattr(plant, "model_description", None)
    return definitions_of(md) if md is not None else {}


def _new_plant(fmu: Path, instance_name: str) -> object:
    return (SystemPlant(fmu, instance_name=instance_name) if plant_kind(fmu) == "system"
            else open_fmu(fmu, instance_name))


def _bind(plant: object, mapping: Path | None) -> Binding:
    defs = unit_definitions(plant)
    if mapping is not None:
        return load_binding(mapping, plant.variables, defs)
    return default_binding(plant.variables, defs)


def open_plant(fmu: Path, mapping: Path | None = None,
               instance_name: str = "plant") -> tuple[object, Binding]:
    """The plant and its binding; without a mapping file every role binds by name.

    ``binding.notes`` holds remarks for the user (roles left unbound, units overridden).
    """
    plant = _new_plant(fmu, instance_name)
    try:
        binding = _bind(plant, mapping)
    except BaseException:
        plant.close()
        raise
    return plant, binding


@contextlib.contextmanager
def opened_plant(fmu: Path, mapping: Path | None = None,
                 instance_name: str = "plant") -> Iterator[tuple[object, Binding]]:
    """:func:`open_plant` for a ``with`` block: the plant is freed at its end or, inside
    :func:`hil.plant.reuse.reusing_plants`, reset and handed back for the next run."""
    pool = active_pool()
    if pool is None:
        plant, binding = open_plant(fmu, mapping, instance_name)
        with plant:
            yield plant, binding
        return
    key = pool_key(fmu, instance_name)
    plant = pool.take(key, lambda: _new_plant(fmu, instance_name))
    try:
        yield plant, _bind(plant, mapping)
    except BaseException:
        pool.discard(plant)
        raise
    pool.give_back(key, plant)


def binding_for(fmu: str | Path, mapping: str | Path | None = None) -> Binding:
    """The binding ``open_plant`` would return, from the model description(s) only (an FMU
    is not instantiated; a system file is, to wire it). For checks before a run starts."""
    if is_system_file(fmu):
        plant, binding = open_plant(Path(fmu), Path(mapping) if mapping else None, "probe")
        plant.close()
        return binding
    md = read_model_description(fmu)
    variables, defs = variables_of(md), definitions_of(md)
    if mapping is not None:
        return load_binding(mapping, variables, defs)
    return default_binding(variables, defs)


def start_values_for(plant: object, values: Mapping[str, object],
                     notes: list[str] | None = None) -> dict[str, object]:
    """``values`` without the bench's own start values (``damper_mode``) that the plant lacks.

    A third-party FMU has its own damper and no ``damper_mode``; user values (``--set``,
    ``[parameters]``) are kept, so a wrong name still fails with a clear error.
    """
    out = dict(values)
    for name in BENCH_START_VALUES:
        if name in out and name not in plant.variables:
            del out[name]
            if notes is not None:
                notes.append(f"the plant has no '{name}'; the bench does not set it (the "
                             "FMU's own damper model applies)")
    return out


def bench_start_values(damper: str, set_values: Mapping[str, object]) -> dict[str, object]:
    """The start values of a run: the damper mode, then the user's ``--set`` values."""
    return {"damper_mode": DAMPERS[damper], **set_values}


def parameter_values(path: str | Path, names: Iterable[str]) -> dict[str, float]:
    """Start values of the named real parameters from the model description(s) only.

    For a system file, each name is looked up in the components in order (first found).
    """
    names = list(names)
    if is_system_file(path):
        out: dict[str, float] = {}
        for comp in read_system(path).fmus:
            found = parameter_values(comp.path, [n for n in names if n not in out])
            md = read_model_description(comp.path) if found else None
            given = parameters_in_fmu_units(f"system file '{path}'", comp, variables_of(md),
                                            definitions_of(md)) if found else {}
            for k, v in found.items():
                out[k] = float(given.get(k, v))
        return out
    by_name = variables_of(read_model_description(path))
    out = {}
    for n in names:
        v = by_name.get(n)
        if v is not None and v.start is not None:
            try:
                out[n] = float(v.start)
            except ValueError:
                continue
    return out


def plant_parameters(fmu: Path, set_values: Mapping[str, object]) -> dict[str, float]:
    """The plant's vehicle parameters: model-description start values, then ``--set``."""
    values = parameter_values(fmu, PARAMETER_NAMES)
    values.update({k: float(v) for k, v in set_values.items() if k in PARAMETER_NAMES})
    return values
