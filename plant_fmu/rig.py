"""Drive the ``mr_damper_rig`` FMU with a sinusoidal piston motion (characterization)."""

from __future__ import annotations

import shutil
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from . import fmu_path


@dataclass(frozen=True)
class SineRun:
    """Samples of one sinusoidal rig run (SI units)."""

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    force: np.ndarray
    field: np.ndarray

    def force_at_peak_velocity(self) -> tuple[float, float]:
        """Force at the last +peak and -peak of the velocity (x = 0 crossings), N."""
        ip = int(np.argmax(np.where(self.t > self.t[-1] - self._period(), self.v, -np.inf)))
        im = int(np.argmin(np.where(self.t > self.t[-1] - self._period(), self.v, np.inf)))
        return float(self.force[ip]), float(self.force[im])

    def _period(self) -> float:
        crossings = np.nonzero(np.diff(np.sign(self.x)) > 0)[0]
        return float(np.median(np.diff(self.t[crossings]))) if len(crossings) > 2 else 1.0


def sine_test(current: float | np.ndarray, amplitude: float, freq: float, cycles: int = 3,
              dt: float = 1e-3, params: Mapping[str, float] | None = None) -> SineRun:
    """Run the rig for ``cycles`` periods of x = amplitude sin(2 pi freq t) [m] at coil
    ``current`` [A] (a constant, or one value per step), sampling every ``dt`` [s]."""
    path = fmu_path("mr_damper_rig", 2)
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipdir = extract(path)
    n = int(round(cycles / freq / dt))
    t = np.arange(n + 1) * dt
    w = 2 * np.pi * freq
    x, v = amplitude * np.sin(w * t), amplitude * w * np.cos(w * t)
    cur = np.broadcast_to(np.asarray(current, dtype=float), t.shape)
    force, field = np.empty_like(t), np.empty_like(t)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="rig")
    try:
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        for name, value in (params or {}).items():
            fmu.setReal([vr[name]], [float(value)])
        fmu.setReal([vr["defl"], vr["defl_vel"], vr["current"]], [x[0], v[0], cur[0]])
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        out = [vr["damper_force"], vr["field_current"]]
        inp = [vr["defl"], vr["defl_vel"], vr["current"]]
        for k in range(n + 1):
            fmu.setReal(inp, [x[k], v[k], cur[k]])
            force[k], field[k] = fmu.getReal(out)
            if k < n:
                fmu.doStep(t[k], dt)
        fmu.terminate()
    finally:
        fmu.freeInstance()
        shutil.rmtree(unzipdir, ignore_errors=True)
    return SineRun(t, x, v, force, field)
