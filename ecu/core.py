"""The ECU's computation for one tick: estimation -> control law -> inverse MR model.

The same :class:`EcuCore` object runs in the offline simulation (``hil``, one process)
and in the ECU CAN node (``ecu-run``), so that both compute exactly the same commands.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import NamedTuple

from ecu.errors import ParameterError
from ecu.estimation import Estimator
from ecu.laws import ControlLaw
from ecu.mr_model import MRInverseModel
from ecu.params import SuspensionParams

__all__ = ["Command", "EcuCore"]


class Command(NamedTuple):
    """What the ECU commands for one tick (immutable; a named tuple, cheap to make each tick).

    Attributes:
        current: MR coil current [A] in [0, i_max] (0 when the core has no MR model).
        c_demand: damping coefficient the law demands [N s/m] in [c_min, c_max]; a bench
            with an ideal (linear) damper uses this.
        force_demand: c_demand * defl_vel [N], the force the MR model is inverted for
            (positive in the direction of the deflection velocity, like the damper force).
    """

    current: float
    c_demand: float
    force_demand: float


class EcuCore:
    """One ECU: an estimator, a control law and (for an MR damper) an inverse model.

    Args:
        law: the control law.
        estimator: turns the measurement into the law's signals.
        inverse_model: the inverse MR model; None for an ideal damper (current = 0 A).
        params: suspension parameters; defaults to the law's.

    ``step`` raises :class:`ecu.errors.MeasurementError` (state untouched) when the
    measurement lacks a signal or holds a non-finite value; the caller decides the
    failsafe.
    """

    def __init__(
        self,
        law: ControlLaw,
        estimator: Estimator,
        inverse_model: MRInverseModel | None = None,
        params: SuspensionParams | None = None,
    ) -> None:
        self.law = law
        self.estimator = estimator
        self.inverse_model = inverse_model
        self.params = params if params is not None else law.params
        provided = {"body_vel", "wheel_vel", "defl_vel", "susp_defl", "body_acc", "wheel_acc"}
        missing = law.needs - provided
        if missing:
            raise ParameterError(f"law {law.name!r} needs unknown signals {sorted(missing)}")
        if inverse_model is not None and inverse_model.i_max > self.params.i_max + 1e-12:
            raise ParameterError(
                f"inverse model i_max {inverse_model.i_max} A exceeds params.i_max "
                f"{self.params.i_max} A"
            )
        self.signals: dict[str, float] = {}
        self.last: Command | None = None

    def parameters(self) -> dict:
        """What the core runs with: vehicle parameters (SI), the law and its options, the
        estimator kind and whether the inverse MR model is on (JSON-ready)."""
        return {"vehicle": dataclasses.asdict(self.params), "law": self.law.name,
                "law_options": self.law.options(),
                "estimator": getattr(self.estimator, "kind", type(self.estimator).__name__),
                "mr_model": self.inverse_model is not None}

    @property
    def needs(self) -> frozenset[str]:
        """Measurement keys ``step`` reads."""
        return self.estimator.needs

    def step(self, measurement: Mapping[str, float], dt: float) -> Command:
        """Compute the command for one tick from the newest measurement; dt [s] since the last.

        The MR loop is chosen by the sign of the relative (piston) acceleration
        body_acc - wheel_acc: negative -> upper loop, otherwise lower loop.
        """
        signals = self.estimator.update_from(measurement, dt)
        c = self.law.demand(signals)
        v = signals["defl_vel"]
        force = c * v
        if self.law.fixed_current is not None:
            current = self.law.fixed_current
        elif self.inverse_model is None:
            current = 0.0
        else:
            acc = signals["body_acc"] - signals["wheel_acc"]
            current = self.inverse_model.current_scalar(force, v, acc)
        self.signals = signals
        command = Command(current, c, force)
        self.last = command
        return command

    def reset(self) -> None:
        """Forget the estimator state (e.g. after a failsafe period)."""
        self.estimator.reset()
        self.signals = {}
        self.last = None
