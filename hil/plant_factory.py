"""Open the plant of a run: an FMU (ours or a third party's) and its role binding."""

from __future__ import annotations

from pathlib import Path

from hil.binding import Binding
from hil.fmu_plant import FmuPlant


def open_plant(fmu: Path, mapping: Path | None = None,
               instance_name: str = "plant") -> tuple[FmuPlant, Binding]:
    """The plant and its binding; without a mapping file every role binds by name."""
    plant = FmuPlant(fmu, instance_name=instance_name)
    binding = Binding.by_name(set(plant.variables))
    return plant, binding
