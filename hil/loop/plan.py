"""What one bench run steps: the plant, its road, the step and the folder it writes to."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from hil.config import RunConfig
from hil.ecu_link.bus_choice import BusChoice
from hil.road import Road
from hil.sensors import SensorModel


@dataclass(frozen=True)
class RunPlan:
    """A run reduced to what the loop needs (SI units).

    ``start_values`` are the FMU start values of this run (damper mode and ``--set``);
    ``fmu_params`` the vehicle parameters the ECU must know (ms, mu, ks, ku, c_passive, ...);
    ``bus`` the CAN bus of a real-time run; ``notes`` the warnings of the checks before it;
    ``sensor_model`` the car's sensors (None: perfect).
    """

    config: RunConfig
    fmu: Path
    road: Road
    h: float
    n_ticks: int
    folder: Path
    start_values: dict = field(default_factory=dict)
    fmu_params: dict = field(default_factory=dict)
    bus: BusChoice | None = None
    notes: tuple[str, ...] = ()
    sensor_model: SensorModel | None = None

    @property
    def duration(self) -> float:
        """The planned length of the run [s]."""
        return self.n_ticks * self.h

    @property
    def c_passive(self) -> float:
        """The plant's passive damping [N s/m] (the failsafe and the baseline command)."""
        return self.fmu_params.get("c_passive", 1600.0)
