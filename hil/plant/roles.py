"""Which roles a run needs the plant to bind: the ECU's sensors, the controller's needs, the
damper's input. Answered from a binding, before anything runs."""

from __future__ import annotations

from ecu.estimation import make_estimator
from ecu.factory import SENSOR_MODES
from ecu.laws import make_law
from ecu.params import SuspensionParams
from hil.errors import ConfigError
from hil.plant.binding import OUTPUT_ROLES, REQUIRED_OUTPUTS, Binding
from hil.plant.dampers import DAMPER_INPUT


def controller_needs(controller: str, sensors: str = "estimated") -> frozenset[str]:
    """The plant outputs (roles) the ECU reads with ``controller`` and ``sensors``."""
    make_law(controller, SuspensionParams())  # raises on an unknown name
    kind = SENSOR_MODES.get(sensors)
    if kind is None:
        raise ConfigError(f"unknown sensors '{sensors}'; choose one of {', '.join(SENSOR_MODES)}")
    return frozenset(make_estimator(kind).needs)


def missing_role_pairs(binding: Binding, controller: str | None, sensors: str,
                       damper: str | None) -> list[tuple[str, str]]:
    """(role, one-line reason) for each role the run needs and the binding lacks."""
    out = []
    need: frozenset[str] = frozenset()
    if controller is not None:
        need = controller_needs(controller, sensors)
        out += [(r, f"{controller} with {sensors} sensors needs {r}; the mapping binds none")
                for r in OUTPUT_ROLES if r in need and r not in binding.outputs]
    out += [(r, f"the bench needs {r} (what the ECU's sensors measure); the mapping binds "
             "none") for r in REQUIRED_OUTPUTS if r not in binding.outputs and r not in need]
    role = DAMPER_INPUT.get(damper or "")
    if role and role not in binding.inputs:
        out.append((role, f"the {damper} damper is driven through the input {role}; the "
                    "mapping binds none (if the FMU has a damper of its own, run with "
                    "--damper passive)"))
    return out


def missing_roles(binding: Binding, controller: str | None = None,
                  sensors: str = "estimated", damper: str | None = None) -> list[str]:
    """One line per role the run needs and the binding lacks (empty when all are bound).

    With ``controller``, the ECU's needs are named after it ("mixed with estimated sensors
    needs wheel_acc; ..."); the outputs every run needs are checked in any case.
    """
    return [msg for _role, msg in missing_role_pairs(binding, controller, sensors, damper)]


def require_roles(binding: Binding, controller: str | None = None, sensors: str = "estimated",
                  damper: str | None = None) -> None:
    """Raise ConfigError listing every missing role (call before the run starts)."""
    missing = missing_roles(binding, controller, sensors, damper)
    if missing:
        raise ConfigError("; ".join(missing) + " (map them in the mapping file, see "
                          "docs/third-party-fmu.md)")
