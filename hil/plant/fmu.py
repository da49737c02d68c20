"""A small typed adapter over fmpy for FMI 2.0 and 3.0 co-simulation FMUs.

It owns extraction, value-reference look-up by name, start values, initialisation, stepping,
the FMU's own log messages and clean-up. FMI failures become :class:`~hil.errors.FmuError`
carrying what the FMU logged. Readers and writers are prepared once, so that a real-time
tick does no name look-up and allocates no ctypes arrays.
"""

from __future__ import annotations

import contextlib
import ctypes
import difflib
import functools
import math
import os
import shutil
from collections import deque
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path

import fmpy
from fmpy import fmi2, fmi3
from fmpy.fmi1 import FMICallException

from hil.errors import ConfigError, FmuError, PlantDiverged, PlantStopped
from hil.plant.model_description import (
    VariableInfo,
    binary_problem,
    fmi_major,
    read_model_description,
    variables_of,
)

_STATUS = ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"]


INTERFACES = {"cs": "co-simulation", "me": "model exchange"}


class FmuInstance:
    """One instantiated FMI 2.0 or 3.0 FMU (``interface`` "cs" or "me"): life cycle, variables
    by name, prepared readers and writers, and errors that carry what the FMU logged.

    Use as a context manager; ``initialize`` must be called before stepping.
    """

    def __init__(self, path: str | Path, instance_name: str = "plant", log_calls: bool = False,
                 interface: str = "cs"):
        path = Path(path)
        md = read_model_description(path)
        kind = md.coSimulation if interface == "cs" else md.modelExchange
        if kind is None:
            raise ConfigError(f"'{path}' has no {INTERFACES[interface]} interface; export it "
                              f"as FMI {INTERFACES[interface]}")
        self.model_description = md
        self.path = path
        self.fmi_version = fmi_major(md)
        self.variables: dict[str, VariableInfo] = variables_of(md)
        self.messages: deque[str] = deque(maxlen=64)
        try:
            self._unzip_dir = fmpy.extract(str(path))
        except Exception as exc:  # fmpy raises bare exceptions for archives it cannot take
            raise ConfigError(f"'{path}' cannot be extracted: {exc}") from exc
        self._initialized = False
        self._terminated = False
        cwd = os.getcwd()
        try:
            self._instantiate(kind.modelIdentifier, instance_name, log_calls, interface)
        except FMICallException as exc:
            shutil.rmtree(self._unzip_dir, ignore_errors=True)
            raise self.error(exc) from exc
        except ConfigError:
            shutil.rmtree(self._unzip_dir, ignore_errors=True)
            raise
        except Exception as exc:
            shutil.rmtree(self._unzip_dir, ignore_errors=True)
            raise ConfigError(
                f"cannot load '{path}': {exc}; does it hold a binary for this platform "
                f"({fmpy.platform})?"
            ) from exc
        finally:
            # fmpy changes into the binary's folder to load it and stays there when the load
            # fails; that folder is deleted above, which would leave the process nowhere
            os.chdir(cwd)

    # -- life cycle ------------------------------------------------------------------------
    def _instantiate(self, model_identifier: str, instance_name: str, log_calls: bool,
                     interface: str) -> None:
        """Load the binary and instantiate it for ``interface`` "cs" or "me", with our logger."""
        md = self.model_description
        problem = binary_problem(self.path, md, md.coSimulation if interface == "cs"
                                 else md.modelExchange)
        if problem:
            raise ConfigError(f"'{self.path}' {problem}")
        kwargs = dict(
            guid=md.guid if self.fmi_version == 2 else md.instantiationToken,
            unzipDirectory=self._unzip_dir,
            modelIdentifier=model_identifier,
            instanceName=instance_name,
        )
        if log_calls:
            kwargs["fmiCallLogger"] = lambda msg: self.messages.append(msg)
        if self.fmi_version == 2:
            self._fmu = (fmi2.FMU2Slave if interface == "cs" else fmi2.FMU2Model)(**kwargs)

            def logger(env, name, status, category, message):  # noqa: ARG001
                self._record_log(status, category, message)

            callbacks = fmi2.fmi2CallbackFunctions()
            callbacks.logger = fmi2.fmi2CallbackLoggerTYPE(logger)
            callbacks.allocateMemory = fmi2.fmi2CallbackAllocateMemoryTYPE(fmi2.calloc)
            callbacks.freeMemory = fmi2.fmi2CallbackFreeMemoryTYPE(fmi2.free)
            self._callbacks = callbacks
            self._fmu.instantiate(callbacks=callbacks, loggingOn=True)
        else:
            self._fmu = (fmi3.FMU3Slave if interface == "cs" else fmi3.FMU3Model)(**kwargs)

            def log_message(env, status, category, message):  # noqa: ARG001
                self._record_log(status, category, message)

            self._fmu.instantiate(loggingOn=True, logMessage=log_message)
        if not log_calls:
            self._quiet_call_logging()

    def _quiet_call_logging(self) -> None:
        """Keep the FMU's warning, error and event categories, drop per-call traces.

        An FMU that formats a message and calls back into Python on every FMI call costs
        microseconds per call in the real-time tick; ``log_calls`` keeps everything.
        """
        names = [c.name for c in getattr(self.model_description, "logCategories", [])]
        keep = [n for n in names if "call" not in n.lower() and n.lower() not in
                ("logall", "all")]
        if names and keep and len(keep) < len(names):
            try:
                self._fmu.setDebugLogging(True, keep)
            except FMICallException:
                pass  # an FMU that rejects its own categories keeps logging everything

    def _record_log(self, status: int, category: bytes | None, message: bytes | None) -> None:
        label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
        cat = category.decode(errors="replace") if category else ""
        text = message.decode(errors="replace") if message else ""
        self.messages.append(f"[{label}] {cat}: {text}".strip())

    def error(self, exc: FMICallException, cls: type[FmuError] = FmuError) -> FmuError:
        """The bench's error for a failed FMI call, with what the FMU logged."""
        label = _STATUS[exc.status] if 0 <= exc.status < len(_STATUS) else str(exc.status)
        logged = "; ".join(m for m in self.messages if not m.startswith("[OK]"))
        detail = f" (FMU said: {logged})" if logged else ""
        return cls(f"{exc.function} returned {label}{detail}")

    def initialize(self, start_time: float = 0.0, start_values: Mapping[str, object] | None = None,
                   stop_time: float | None = None) -> None:
        """Set start values (parameters and inputs), then run the FMU's initialisation."""
        try:
            if self.fmi_version == 2:
                self._fmu.setupExperiment(startTime=start_time, stopTime=stop_time)
            self._set_many(start_values or {})
            if self.fmi_version == 2:
                self._fmu.enterInitializationMode()
            else:
                self._fmu.enterInitializationMode(startTime=start_time, stopTime=stop_time)
            self._fmu.exitInitializationMode()
        except FMICallException as exc:
            raise self.error(exc) from exc
        self._initialized = True

    def terminate(self) -> None:
        """End the simulation; safe to call twice and after a failure."""
        if self._initialized and not self._terminated:
            with contextlib.suppress(FMICallException):
                self._fmu.terminate()
        self._terminated = True

    def reset(self) -> None:
        """Terminate, then back to the state right after instantiation (``fmi2Reset`` /
        ``fmi3Reset``) for another run; FmuError when the FMU refuses."""
        self.terminate()
        try:
            self._fmu.reset()
        except FMICallException as exc:
            raise self.error(exc) from exc
        self._initialized = self._terminated = False
        self.messages.clear()

    def close(self) -> None:
        """Terminate, free the instance and delete the extracted files."""
        if getattr(self, "_fmu", None) is not None:
            self.terminate()
            with contextlib.suppress(Exception):
                self._fmu.freeInstance()
            self._fmu = None
        shutil.rmtree(self._unzip_dir, ignore_errors=True)

    def __enter__(self) -> FmuInstance:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # -- variables -------------------------------------------------------------------------
    def variable(self, name: str) -> VariableInfo:
        """Look a variable up by name; a clear error lists close names when it is missing."""
        try:
            return self.variables[name]
        except KeyError:
            close = difflib.get_close_matches(name, self.variables, n=3)
            hint = f"; did you mean {', '.join(close)}?" if close else ""
            raise ConfigError(
                f"the FMU '{self.path.name}' has no variable '{name}'{hint}"
            ) from None

    def names(self, causality: str) -> list[str]:
        """Names of the variables of one causality (input, output, parameter, ...)."""
        return [v.name for v in self.variables.values() if v.causality == causality]

    def _set_many(self, values: Mapping[str, object]) -> None:
        for name, value in values.items():
            info = self.variable(name)
            vr = [info.value_reference]
            if info.type in ("Real", "Float64", "Float32"):
                fn = self._fmu.setReal if self.fmi_version == 2 else self._fmu.setFloat64
                fn(vr, [float(value)])
            elif info.type in ("Integer", "Int32", "Enumeration", "Int64", "UInt32"):
                fn = self._fmu.setInteger if self.fmi_version == 2 else self._fmu.setInt32
                fn(vr, [int(value)])
            elif info.type == "Boolean":
                self._fmu.setBoolean(vr, [bool(value)])
            elif info.type == "String":
                self._fmu.setString(vr, [str(value)])
            else:
                raise ConfigError(
                    f"variable '{name}' has type {info.type}, which the bench cannot set"
                )

    def _real_array_fn(self, getter: bool) -> Callable:
        if self.fmi_version == 2:
            return self._fmu.fmi2GetReal if getter else self._fmu.fmi2SetReal
        return self._fmu.fmi3GetFloat64 if getter else self._fmu.fmi3SetFloat64

    def _prepared_call(self, names: Sequence[str], getter: bool) -> tuple[Callable, object]:
        """One FMI get/set call of the named reals, its arguments bound once; and the value
        buffer it reads from or writes to."""
        n = len(names)
        vrs = (ctypes.c_uint32 * n)(*[self.variable(x).value_reference for x in names])
        vals = (ctypes.c_double * n)()
        args = (self._fmu.component, vrs, n, vals) + ((n,) if self.fmi_version == 3 else ())
        return functools.partial(self._real_array_fn(getter), *args), vals

    def real_writer(self, names: Sequence[str]) -> Callable[[Sequence[float]], None]:
        """Return ``write(values)`` setting the named real variables in one FMI call."""
        call, vals = self._prepared_call(names, getter=False)

        def write(values: Sequence[float]) -> None:
            vals[:] = values
            try:
                call()
            except FMICallException as exc:
                raise self.error(exc) from exc

        return write

    def real_reader(self, names: Sequence[str]) -> Callable[[], list[float]]:
        """Return ``read() -> list`` of the named real variables, read in one FMI call."""
        call, vals = self._prepared_call(names, getter=True)

        def read() -> list[float]:
            try:
                call()
            except FMICallException as exc:
                raise self.error(exc) from exc
            return vals[:]

        return read

    def get(self, names: Iterable[str]) -> dict[str, float]:
        """Read real variables by name (convenience, not for the real-time tick)."""
        names = list(names)
        return dict(zip(names, self.real_reader(names)(), strict=True))

    @property
    def handle(self) -> object:
        """fmpy's FMU object (for an integrator that drives the FMI calls itself)."""
        return self._fmu


class FmuPlant(FmuInstance):
    """An FMI 2.0 or 3.0 co-simulation FMU stepped at fixed communication points."""

    def __init__(self, path: str | Path, instance_name: str = "plant", log_calls: bool = False):
        super().__init__(path, instance_name, log_calls, interface="cs")

    def do_step(self, t: float, h: float) -> None:
        """Advance from communication point ``t`` by ``h`` [s].

        Raises PlantStopped when the FMU ends the simulation itself, FmuError otherwise.
        """
        try:
            if self.fmi_version == 2:
                self._fmu.doStep(t, h)
                return
            _event, terminate, early, last = self._fmu.doStep(t, h)
        except FMICallException as exc:
            raise self.step_error(exc) from exc
        stop = fmi3_step_end(terminate, early, last)
        if stop is not None:
            raise stop

    def step_error(self, exc: FMICallException) -> FmuError:
        """The error of a failed doStep: PlantStopped when an FMI 2.0 FMU has ended the
        simulation itself (it returned discard and says it terminated), else FmuError."""
        if self.fmi_version == 2 and exc.status == 2 and self._fmi2_terminated():
            return self.error(exc, PlantStopped)
        return self.error(exc)

    def _fmi2_terminated(self) -> bool:
        try:
            return self._fmu.getBooleanStatus(fmi2.fmi2Terminated)
        except FMICallException:
            return True


def fmi3_step_end(terminate: bool, early: bool, last: float) -> FmuError | None:
    """The error of an FMI 3.0 doStep that asked to terminate or returned early at ``last``
    [s] (PlantStopped, FmuError), None when it did neither."""
    if terminate:
        return PlantStopped(f"the FMU asked to terminate the simulation at t = {last:.6g} s")
    if early:
        return FmuError(f"the FMU returned early from doStep at t = {last:.6g} s")
    return None


def check_finite(names: Sequence[str], values: Sequence[float], t: float) -> None:
    """Raise PlantDiverged naming the first output that is NaN or Inf."""
    for name, v in zip(names, values, strict=True):
        if not math.isfinite(v):
            raise PlantDiverged(f"output '{name}' became {v} at t = {t:.6g} s; the plant diverged")
