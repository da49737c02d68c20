"""The one declaration of every FMU variable.

Each model's variables are listed here once, in value-reference order. From these tables
:mod:`plant_fmu.codegen` writes the C header with the value-reference enum and the start
values, the C table the FMI glue uses for its checks, and the FMI 2.0 / 3.0 model
descriptions. Nothing else in the package names a value reference.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

VarType = Literal["Real", "Integer"]
Causality = Literal["independent", "parameter", "input", "output"]
Variability = Literal["fixed", "tunable", "continuous", "discrete"]


@dataclass(frozen=True)
class Variable:
    """One scalar FMU variable (SI units)."""

    name: str
    causality: Causality
    description: str
    unit: str = ""
    start: float | int | None = None
    type: VarType = "Real"
    variability: Variability = "continuous"
    min: float | None = None
    max: float | None = None


@dataclass(frozen=True)
class ModelSpec:
    """An FMU model: identifier, description, variables (value reference = list index)."""

    identifier: str
    description: str
    variables: tuple[Variable, ...]
    c_sources: tuple[str, ...]  # relative to plant_fmu/c, besides the shared glue
    default_stop_time: float = 5.0
    default_step: float = 1e-3
    vr: dict[str, int] = field(init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        names = [v.name for v in self.variables]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate variable names in {self.identifier}")
        object.__setattr__(self, "vr", {n: i for i, n in enumerate(names)})

    def by_causality(self, causality: Causality) -> list[tuple[int, Variable]]:
        """(value reference, variable) pairs of one causality."""
        return [(i, v) for i, v in enumerate(self.variables) if v.causality == causality]


def _par(name: str, start: float, unit: str, desc: str, **kw: float) -> Variable:
    return Variable(name, "parameter", desc, unit, start, variability="fixed", **kw)


def _out(name: str, unit: str, desc: str) -> Variable:
    return Variable(name, "output", desc, unit)


TIME = Variable("time", "independent", "Simulation time", "s")

# Solver and MR damper parameters, shared by both models. Defaults: see docs/plant.md.
SOLVER = (_par("h_int", 1e-4, "s", "Internal fixed step of the embedded RK4 solver", min=0.0),)
MR_PARAMS = (
    _par("I_max", 3.5, "A", "Maximum coil current of the MR damper", min=0.0),
    _par("tau", 0.015, "s", "Time constant of the field lag behind the current", min=0.0),
    _par("mr_alpha_a", 4.0e4, "N/m", "Bouc-Wen gain alpha at 0 A"),
    _par("mr_alpha_b", 5.0e5, "N/(m.A)", "Bouc-Wen gain alpha, slope with current"),
    _par("mr_c0_a", 650.0, "N.s/m", "Post-yield viscous coefficient c0 at 0 A"),
    _par("mr_c0_b", 500.0, "N.s/(m.A)", "Post-yield viscous coefficient c0, slope with current"),
    _par("mr_c1_a", 12000.0, "N.s/m", "Pre-yield (low velocity) coefficient c1 at 0 A"),
    _par("mr_c1_b", 6000.0, "N.s/(m.A)", "Pre-yield coefficient c1, slope with current"),
    _par("mr_k0", 1000.0, "N/m", "Stiffness k0 in series with c1 (controls high-velocity loop)"),
    _par("mr_k1", 0.0, "N/m", "Accumulator stiffness k1 (preload absorbed in the equilibrium)"),
    _par("mr_gamma", 2.0e6, "1/m2", "Bouc-Wen shape coefficient gamma"),
    _par("mr_beta", 2.0e6, "1/m2", "Bouc-Wen shape coefficient beta"),
    _par("mr_A", 1.0, "", "Bouc-Wen coefficient A"),
    _par("mr_n", 2.0, "", "Bouc-Wen exponent n", min=1.0),
)

QUARTER_CAR = ModelSpec(
    identifier="quarter_car",
    description="2-DOF quarter car (Table 2 of the source paper) with a passive, ideal or "
    "hysteretic MR damper; embedded RK4 solver",
    variables=(
        TIME,
        _par("ms", 317.5, "kg", "Sprung (body) mass"),
        _par("mu", 45.4, "kg", "Unsprung (wheel) mass"),
        _par("ks", 20000.0, "N/m", "Suspension spring stiffness"),
        _par("ku", 192000.0, "N/m", "Tire stiffness"),
        _par("c_passive", 1600.0, "N.s/m", "Damping coefficient of the passive damper"),
        _par("c_min", 1200.0, "N.s/m", "Lower limit of the ideal damper coefficient"),
        _par("c_max", 3500.0, "N.s/m", "Upper limit of the ideal damper coefficient"),
        Variable(
            "damper_mode", "parameter",
            "Damper: 0 passive, 1 ideal (c_cmd), 2 MR (current), 3 external (ext_damper_force)",
            start=0, type="Integer", variability="fixed", min=0, max=3,
        ),
        *SOLVER,
        *MR_PARAMS,
        Variable("zr", "input", "Road height under the tire", "m", 0.0),
        Variable("zr_rate", "input",
                 "Slope of the road height over the coming step: inside a step of length h "
                 "from tc the road is zr + zr_rate (t - tc), and after it the outputs are "
                 "those of the road at tc + h (0: the road held over the step)", "m/s", 0.0),
        Variable("current", "input", "MR damper coil current (damper_mode 2), in [0, I_max]",
                 "A", 0.0, min=0.0),
        Variable("c_cmd", "input", "Commanded damping coefficient (damper_mode 1)", "N.s/m",
                 1600.0),
        Variable("ext_damper_force", "input",
                 "Force of an external damper model (damper_mode 3), e.g. the mr_damper_rig "
                 "FMU driven by susp_defl and defl_vel", "N", 0.0),
        _out("body_acc", "m/s2", "Body (sprung mass) acceleration zs''"),
        _out("wheel_acc", "m/s2", "Wheel (unsprung mass) acceleration zu''"),
        _out("susp_defl", "m", "Suspension deflection zs - zu"),
        _out("body_vel", "m/s", "Body velocity zs'"),
        _out("wheel_vel", "m/s", "Wheel velocity zu'"),
        _out("defl_vel", "m/s", "Deflection velocity zs' - zu'"),
        _out("tire_load", "N", "Dynamic tire load ku (zu - zr)"),
        _out("damper_force", "N", "Damper force on the body's relative motion"),
        _out("body_pos", "m", "Body displacement zs from static equilibrium"),
        _out("wheel_pos", "m", "Wheel displacement zu from static equilibrium"),
        _out("field_current", "A", "Effective (lagged) coil current of the MR model"),
    ),
    c_sources=(
        "physics/quarter_car.c", "physics/mr_damper.c", "models/mr_vars.c",
        "models/quarter_car/model.c",
    ),
)

MR_DAMPER_RIG = ModelSpec(
    identifier="mr_damper_rig",
    description="Test rig of the hysteretic MR damper (modified Bouc-Wen, field lag): "
    "piston motion and current in, force out",
    variables=(
        TIME,
        *SOLVER,
        *MR_PARAMS,
        Variable("defl", "input", "Piston displacement (damper extension)", "m", 0.0),
        Variable("defl_vel", "input", "Piston velocity", "m/s", 0.0),
        Variable("current", "input", "Coil current, in [0, I_max]", "A", 0.0, min=0.0),
        _out("damper_force", "N", "Damper force"),
        _out("field_current", "A", "Effective (lagged) coil current of the MR model"),
    ),
    c_sources=("physics/mr_damper.c", "models/mr_vars.c", "models/mr_damper_rig/model.c"),
    default_stop_time=2.0,
)

MODELS: dict[str, ModelSpec] = {m.identifier: m for m in (QUARTER_CAR, MR_DAMPER_RIG)}
