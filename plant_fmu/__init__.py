"""The plant FMUs of the bench: a 2-DOF quarter car with a passive, ideal or hysteretic MR
damper, and an MR damper test rig, as FMI 2.0 and FMI 3.0 co-simulation FMUs compiled from
the C sources in ``plant_fmu/c`` on first use.

>>> from plant_fmu import fmu_path
>>> fmu_path("quarter_car", fmi_version=2)  # doctest: +SKIP
PosixPath('/home/me/.cache/suspension-hil/fmu/<hash>/fmi2/quarter_car.fmu')
"""

from __future__ import annotations

from pathlib import Path

from .build import build_all, cache_dir, ensure_fmu
from .errors import BuildError, CompilerNotFoundError, PlantFmuError, UnknownModelError
from .variables import MODELS

__all__ = [
    "MODELS",
    "BuildError",
    "CompilerNotFoundError",
    "PlantFmuError",
    "UnknownModelError",
    "build_all",
    "cache_dir",
    "fmu_path",
]


def fmu_path(model: str = "quarter_car", fmi_version: int = 2) -> Path:
    """Path of the built FMU of ``model`` ("quarter_car" or "mr_damper_rig") for FMI
    ``fmi_version`` (2 or 3), compiled and cached on first use."""
    return ensure_fmu(model, fmi_version)
