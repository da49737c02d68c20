"""How the bench's roles bind to a plant FMU's variables.

The bench speaks in roles (road height ``zr``, damper ``current``, ``c_cmd``, outputs
``body_acc`` ...); a :class:`Binding` says which FMU variable plays each role and how to
convert its value: ``bench_value = scale * fmu_value + offset``. The embedded FMU binds every
role to the variable of the same name.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from can_protocol.signals import SENSOR_SIGNALS

#: Input roles: road height [m], its slope over the step [m/s], coil current [A], damping
#: coefficient [N s/m], force [N].
INPUT_ROLES: dict[str, str] = {"zr": "m", "zr_rate": "m/s", "current": "A", "c_cmd": "N.s/m",
                               "damper_force": "N"}
#: Output roles and their units, in the order the bench records them.
OUTPUT_ROLES: dict[str, str] = {
    "body_acc": "m/s2", "wheel_acc": "m/s2", "susp_defl": "m", "body_vel": "m/s",
    "wheel_vel": "m/s", "defl_vel": "m/s", "tire_load": "N", "damper_force": "N",
    "body_pos": "m", "wheel_pos": "m",
}
#: Input roles the bench writes every tick (``zr_rate``: the road's slope over the step, so
#: that a plant that takes it sees the road of the step's end; optional).
DRIVEN_INPUTS = ("zr", "zr_rate", "current", "c_cmd")
#: Driven inputs a plant may lack without a note (the road is then held over each step).
OPTIONAL_INPUTS = ("zr_rate",)
#: Outputs every plant must provide: what the ECU's sensors measure (the Sensors frame).
REQUIRED_OUTPUTS = SENSOR_SIGNALS


@dataclass(frozen=True)
class VarBinding:
    """One FMU variable playing a role: bench = scale * fmu + offset."""

    name: str
    scale: float = 1.0
    offset: float = 0.0


@dataclass
class Binding:
    """Roles to FMU variables, plus parameter start values to apply.

    ``notes`` are remarks for the user (roles bound by name, roles left unbound, units
    assumed); the run prints them.
    """

    inputs: dict[str, VarBinding] = field(default_factory=dict)
    outputs: dict[str, VarBinding] = field(default_factory=dict)
    parameters: dict[str, object] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    @classmethod
    def by_name(cls, available: set[str]) -> Binding:
        """Bind every role whose name is a variable of the FMU (the built-in names)."""
        return cls({r: VarBinding(r) for r in DRIVEN_INPUTS if r in available},
                   {r: VarBinding(r) for r in OUTPUT_ROLES if r in available})

    def missing_outputs(self, needed: set[str] | frozenset[str]) -> list[str]:
        """Output roles in ``needed`` that nothing binds."""
        return [r for r in OUTPUT_ROLES if r in needed and r not in self.outputs]
