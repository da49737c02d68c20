"""Drive the real plant FMUs (FMI 2.0 or 3.0) from the tests, with the log captured."""

from __future__ import annotations

import ctypes
from collections.abc import Mapping, Sequence
from functools import cache
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi3 import FMU3Slave

from plant_fmu import fmu_path

_libc = ctypes.CDLL(None)
_libc.calloc.restype = ctypes.c_void_p
_libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
_libc.free.argtypes = [ctypes.c_void_p]


@cache
def unpacked(model: str, fmi: int) -> tuple[Path, object, str]:
    """(FMU path, model description, unzip directory) of a built FMU, extracted once."""
    path = fmu_path(model, fmi)
    return path, read_model_description(path), extract(path)


class Plant:
    """One instance of a plant FMU; ``messages`` collects (status, category, text)."""

    def __init__(self, model: str = "quarter_car", fmi: int = 2, guid: str | None = None):
        self.fmi = fmi
        _, self.md, unzipdir = unpacked(model, fmi)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.messages: list[tuple[int, str, str]] = []
        token = guid or (self.md.guid if fmi == 2 else self.md.instantiationToken)
        cls = FMU2Slave if fmi == 2 else FMU3Slave
        self.fmu = cls(guid=token, unzipDirectory=unzipdir,
                       modelIdentifier=self.md.coSimulation.modelIdentifier,
                       instanceName=f"test_{model}")
        self.time = 0.0
        if fmi == 2:
            def log2(env, name, status, cat, msg):
                self.messages.append((status, cat.decode(), msg.decode()))

            self._cb = fmi2CallbackFunctions()
            self._cb.logger = fmi2CallbackLoggerTYPE(log2)
            self._cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(_libc.calloc)
            self._cb.freeMemory = fmi2CallbackFreeMemoryTYPE(_libc.free)
            self.fmu.instantiate(callbacks=self._cb)
            self.fmu.setupExperiment(startTime=0.0)
        else:
            def log3(env, status, cat, msg):
                self.messages.append((status, cat.decode(), msg.decode()))

            self.fmu.instantiate(logMessage=log3)

    def __enter__(self) -> Plant:
        return self

    def __exit__(self, *exc: object) -> None:
        self.fmu.freeInstance()

    def vr(self, name: str) -> int:
        return self.vars[name].valueReference

    def set(self, **values: float) -> None:
        """Set variables by name (Integer ones through the integer setter)."""
        for name, value in values.items():
            v = self.vars[name]
            if v.type in ("Integer", "Int32"):
                (self.fmu.setInteger if self.fmi == 2 else self.fmu.setInt32)(
                    [v.valueReference], [int(value)])
            else:
                (self.fmu.setReal if self.fmi == 2 else self.fmu.setFloat64)(
                    [v.valueReference], [float(value)])

    def get(self, *names: str) -> list[float]:
        """Values of Real variables by name."""
        getter = self.fmu.getReal if self.fmi == 2 else self.fmu.getFloat64
        return list(getter([self.vr(n) for n in names]))

    def init(self) -> None:
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def step(self, dt: float) -> None:
        self.fmu.doStep(self.time, dt)
        self.time = self.time + dt

    def run(self, dt: float, inputs: Mapping[str, np.ndarray | float], n: int,
            outputs: Sequence[str]) -> dict[str, np.ndarray]:
        """n steps of dt [s]; input k is held over step k. Returns outputs at the n + 1
        communication points (sample k with the state at k dt and input k)."""
        names = list(inputs)
        arrays = [np.broadcast_to(np.asarray(inputs[k], float), (n,)) for k in names]
        in_vr = [self.vr(k) for k in names]
        out_vr = [self.vr(k) for k in outputs]
        setter = self.fmu.setReal if self.fmi == 2 else self.fmu.setFloat64
        getter = self.fmu.getReal if self.fmi == 2 else self.fmu.getFloat64
        res = np.empty((n + 1, len(out_vr)))
        t0 = self.time
        for k in range(n):
            if in_vr:
                setter(in_vr, [a[k] for a in arrays])
            res[k] = getter(out_vr)
            self.fmu.doStep(t0 + k * dt, dt)
        self.time = t0 + n * dt
        res[n] = getter(out_vr)
        return {name: res[:, i] for i, name in enumerate(outputs)}

    def errors(self) -> list[str]:
        return [m for s, _, m in self.messages if s >= 3]


def bump_road(t: np.ndarray, height: float = 0.10, length: float = 5.0,
              speed: float = 10.0) -> np.ndarray:
    """1 - cos bump of ``height`` [m] and ``length`` [m] passed at ``speed`` [m/s]."""
    x = speed * t
    return np.where(x <= length, 0.5 * height * (1 - np.cos(2 * np.pi * x / length)), 0.0)


def quarter_car_matrices(ms: float = 317.5, mu: float = 45.4, ks: float = 20000.0,
                         ku: float = 192000.0, c: float = 1600.0):
    """State-space model of eq. 2.1, state (zs, zs', zu, zu'), input zr."""
    a = np.array([[0, 1, 0, 0],
                  [-ks / ms, -c / ms, ks / ms, c / ms],
                  [0, 0, 0, 1],
                  [ks / mu, c / mu, -(ks + ku) / mu, -c / mu]], float)
    b = np.array([0, 0, 0, ku / mu], float)
    return a, b
