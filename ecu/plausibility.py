"""Is a measurement a measurement? The range the ECU accepts for each sensor value.

The limits are the design ranges of the CAN contract (docs/can.md, "Why these ranges"): what
the quarter car reaches on the project's roads with margin (the largest peaks computed there
are 29 m/s2 body and 296 m/s2 wheel acceleration, 0.17 m deflection, 4.3 m/s velocity, ISO
8608 class E at 20 m/s). A frame with a value beyond them (60 g on the body of a car, half a
metre of deflection) is refused by the ECU, counted, and not answered.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

__all__ = ["SensorLimits"]


@dataclass(frozen=True)
class SensorLimits:
    """Largest magnitude accepted per signal: accelerations [m/s2], deflection [m],
    velocities [m/s] (the true velocities of ``--sensors ideal``)."""

    body_acc: float = 50.0
    wheel_acc: float = 500.0
    susp_defl: float = 0.25
    velocity: float = 5.0

    def limit(self, name: str) -> float:
        """The largest magnitude accepted for the signal ``name`` (inf: not checked)."""
        limit = getattr(self, name, None)
        if isinstance(limit, float):
            return limit
        return self.velocity if name.endswith("_vel") else math.inf

    def implausible(self, values: Mapping[str, float]) -> list[str]:
        """The names of the values outside their range (empty: a measurement)."""
        return [name for name, value in values.items()
                if not (math.isfinite(value) and abs(value) <= self.limit(name))]
