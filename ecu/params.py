"""Physical parameters of the quarter car and the limits of its semi-active damper.

Defaults are Table 2 of the paper plus the damper limits the paper leaves out
(``c_min`` = 1200, ``c_max`` = 3500 N s/m, ``i_max`` = 3.5 A; see docs/control.md).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from ecu.errors import ParameterError

__all__ = ["SuspensionParams"]


@dataclass(frozen=True)
class SuspensionParams:
    """Quarter-car parameters (SI units).

    Attributes:
        ms: sprung (body) mass [kg].
        mu: unsprung (wheel) mass [kg].
        ks: suspension spring stiffness [N/m].
        ku: tyre stiffness [N/m].
        c_passive: damping coefficient of the passive reference damper [N s/m].
        c_min: lowest damping the semi-active damper can give [N s/m].
        c_max: highest damping the semi-active damper can give [N s/m].
        i_max: highest MR coil current [A].
    """

    ms: float = 317.5
    mu: float = 45.4
    ks: float = 20000.0
    ku: float = 192000.0
    c_passive: float = 1600.0
    c_min: float = 1200.0
    c_max: float = 3500.0
    i_max: float = 3.5

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f"{field.name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ParameterError(f"{field.name} must be finite, got {value!r}")
            object.__setattr__(self, field.name, float(value))
        for name in ("ms", "mu", "ks", "ku", "c_passive", "i_max"):
            if getattr(self, name) <= 0.0:
                raise ParameterError(f"{name} must be > 0, got {getattr(self, name)!r}")
        if self.c_min < 0.0:
            raise ParameterError(f"c_min must be >= 0, got {self.c_min!r}")
        if not self.c_min < self.c_max:
            raise ParameterError(
                f"c_min must be < c_max, got c_min={self.c_min!r}, c_max={self.c_max!r}"
            )

    def replace(self, **changes: float) -> SuspensionParams:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def clip(self, c: float) -> float:
        """``c`` limited to [c_min, c_max] [N s/m]."""
        return min(max(c, self.c_min), self.c_max)
