"""A Model Exchange FMU (FMI 2.0 or 3.0) integrated by the bench, with the interface of
:class:`~hil.plant.fmu.FmuPlant`.

Solver: classic fixed-step 4th-order Runge-Kutta. Each communication step h (one bench tick)
is cut into n = ceil(h / max_step) equal sub-steps (``max_step`` default 0.5 ms, i.e. 2
sub-steps at 1 kHz: RK4 is stable for oscillation modes up to about 900 Hz at that step, and
each sub-step costs about 16 FMI calls, some 0.1 ms in Python). The inputs are held over the
step (zero-order hold); time at sub-step i is t + i h / n, never accumulated. After each
sub-step the bench calls completedIntegratorStep and reads the event indicators; a sign
change, a time event that is due or a step-event request is handled at the end of that
sub-step by event iteration (no root finding: events are located to within one sub-step),
after which the states are read back. An FMU that asks to terminate raises PlantStopped.
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path

from fmpy.fmi1 import FMICallException

from hil.errors import ConfigError, PlantDiverged, PlantStopped
from hil.plant.fmu import FmuInstance
from hil.plant.model_description import VariableInfo

DEFAULT_MAX_STEP = 5e-4


def _axpy(x: list[float], a: float, k: list[float]) -> list[float]:
    return [xi + a * ki for xi, ki in zip(x, k, strict=True)]


class MePlant:
    """A Model Exchange FMU stepped at fixed communication points by a fixed-step RK4.

    It holds an :class:`~hil.plant.fmu.FmuInstance` (variables, readers, writers, life
    cycle) and adds the integrator; the plant interface is the co-simulation plant's.
    """

    def __init__(self, path: str | Path, instance_name: str = "plant", log_calls: bool = False,
                 max_step: float = DEFAULT_MAX_STEP):
        if not max_step > 0:
            raise ConfigError(f"the Model Exchange sub-step must be > 0 s (got {max_step})")
        self.instance = FmuInstance(path, instance_name, log_calls, interface="me")
        self.max_step = max_step
        md = self.instance.model_description
        self.nx = int(md.numberOfContinuousStates or 0)
        self.nz = int(md.numberOfEventIndicators or 0)
        self._fmu = self.instance.handle
        self._derivatives = (self._fmu.getDerivatives if self.fmi_version == 2
                             else self._fmu.getContinuousStateDerivatives)
        self._x = (ctypes.c_double * max(self.nx, 1))()
        self._dx = (ctypes.c_double * max(self.nx, 1))()
        self._z = (ctypes.c_double * max(self.nz, 1))()
        self._z_prev = [0.0] * self.nz
        self._next_event: float | None = None
        self._raw()

    # -- what the instance owns ------------------------------------------------------------
    @property
    def path(self) -> Path:
        return self.instance.path

    @property
    def model_description(self) -> object:
        return self.instance.model_description

    @property
    def fmi_version(self) -> int:
        return self.instance.fmi_version

    @property
    def variables(self) -> dict[str, VariableInfo]:
        return self.instance.variables

    @property
    def messages(self) -> object:
        return self.instance.messages

    def variable(self, name: str) -> VariableInfo:
        return self.instance.variable(name)

    def names(self, causality: str) -> list[str]:
        return self.instance.names(causality)

    def real_writer(self, names: Sequence[str]) -> Callable[[Sequence[float]], None]:
        return self.instance.real_writer(names)

    def real_reader(self, names: Sequence[str]) -> Callable[[], list[float]]:
        return self.instance.real_reader(names)

    def get(self, names: Iterable[str]) -> dict[str, float]:
        return self.instance.get(names)

    def reset(self) -> None:
        """Back to the state after instantiation, for another run (``initialize`` restarts
        the integrator)."""
        self.instance.reset()

    def close(self) -> None:
        self.instance.close()

    def __enter__(self) -> MePlant:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # -- life cycle ------------------------------------------------------------------------
    def initialize(self, start_time: float = 0.0, start_values: Mapping[str, object] | None = None,
                   stop_time: float | None = None) -> None:
        """Set start values, initialise, settle the initial events, enter continuous time."""
        self.instance.initialize(start_time, start_values, stop_time)
        try:
            self._event_iteration(start_time, enter=False)
            if self.nz:
                self._fmu.getEventIndicators(self._z, self.nz)
                self._z_prev = self._z[:self.nz]
        except FMICallException as exc:
            raise self.instance.error(exc) from exc

    def _event_iteration(self, t: float, enter: bool = True) -> None:
        """Event mode until the discrete states settle, then back to continuous time."""
        fmu = self._fmu
        if enter:
            fmu.enterEventMode()
        for _ in range(100):
            if self.fmi_version == 2:
                (need, terminate, _nom, _val, has_next, t_next) = fmu.newDiscreteStates()
            else:
                (need, terminate, _nom, _val, has_next, t_next) = fmu.updateDiscreteStates()
            if terminate:
                raise PlantStopped(f"the FMU asked to terminate the simulation at t = {t:.6g} s")
            if not need:
                break
        else:
            raise PlantStopped(f"event iteration did not converge at t = {t:.6g} s")
        self._next_event = t_next if has_next else None
        fmu.enterContinuousTimeMode()
        if self.nx:
            fmu.getContinuousStates(self._x, self.nx)

    # -- stepping --------------------------------------------------------------------------
    def _raw(self) -> None:
        """The ctypes functions of the RK4 stages, called without fmpy's wrapper."""
        fns = self._fmu._functions
        p = "fmi2" if self.fmi_version == 2 else "fmi3"
        der = "fmi2GetDerivatives" if self.fmi_version == 2 else \
            "fmi3GetContinuousStateDerivatives"
        self._set_time = fns[f"{p}SetTime"]
        self._set_states = fns[f"{p}SetContinuousStates"]
        self._get_der = fns[der]

    def _f(self, t: float, x: list[float]) -> list[float]:
        """State derivatives at (t, x): three FMI calls, status checked."""
        nx, comp, xs = self.nx, self._fmu.component, self._x
        xs[0:nx] = x
        if (self._set_time(comp, t) > 1 or self._set_states(comp, xs, nx) > 1
                or self._get_der(comp, self._dx, nx) > 1):
            raise FMICallException(function=f"an RK4 stage at t = {t:.6g} s (setTime, "
                                   "setContinuousStates, getDerivatives)", status=3)
        return self._dx[:nx]

    def do_step(self, t: float, h: float) -> None:
        """Advance from ``t`` by ``h`` [s] with RK4 sub-steps (see the module docstring)."""
        n = max(1, math.ceil(h / self.max_step - 1e-9))
        hs = h / n
        nx = self.nx
        try:
            if nx:
                self._fmu.getContinuousStates(self._x, nx)
            x = self._x[:nx]
            for i in range(n):
                t0 = t + i * hs
                t1 = t + (i + 1) * hs if i + 1 < n else t + h
                if nx:
                    k1 = self._f(t0, x)
                    k2 = self._f(t0 + 0.5 * hs, _axpy(x, 0.5 * hs, k1))
                    k3 = self._f(t0 + 0.5 * hs, _axpy(x, 0.5 * hs, k2))
                    k4 = self._f(t1, _axpy(x, hs, k3))
                    x = [a + hs / 6.0 * (b + 2.0 * c + 2.0 * d + e)
                         for a, b, c, d, e in zip(x, k1, k2, k3, k4, strict=True)]
                    self._x[0:nx] = x
                self._fmu.setTime(t1)
                if nx:
                    self._fmu.setContinuousStates(self._x, nx)
                step_event, terminate = self._fmu.completedIntegratorStep()
                if terminate:
                    raise PlantStopped("the FMU asked to terminate the simulation at "
                                       f"t = {t1:.6g} s")
                if self._event_due(t1, step_event):
                    self._event_iteration(t1)
                    x = self._x[:nx]
                    if self.nz:
                        self._fmu.getEventIndicators(self._z, self.nz)
                        self._z_prev = self._z[:self.nz]
        except FMICallException as exc:
            raise self.instance.error(exc) from exc
        if not all(map(math.isfinite, x)):
            raise PlantDiverged(f"a continuous state became {x} at t = {t + h:.6g} s; the "
                                "plant diverged")

    def _event_due(self, t: float, step_event: bool) -> bool:
        due = step_event or (self._next_event is not None and self._next_event <= t + 1e-12)
        if self.nz:
            self._fmu.getEventIndicators(self._z, self.nz)
            z = self._z[:self.nz]
            crossed = any((a > 0) != (b > 0) for a, b in zip(self._z_prev, z, strict=True))
            self._z_prev = z
            due = due or crossed
        return due
