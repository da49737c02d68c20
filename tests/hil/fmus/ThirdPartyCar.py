"""A quarter car as a third party would export it: PythonFMU, FMI 2.0 co-simulation.

Deliberately not our naming: CamelCase names, deflection in millimetres, tyre force with the
opposite sign (compression positive). The damper is a linear one (``DampingRate``) plus an
external force input ``DamperForceIn`` (set ``DampingRate = 0`` and wire the MR damper FMU to
it). Integrated with classic RK4 in sub-steps of at most ``SubStep`` seconds, inputs held
over the communication step. States are deviations from the static equilibrium.

Failure modes for the bench's tests: from ``FailAt`` [s] on, ``FailMode`` 1 makes every
output NaN (status OK), 2 makes ``do_step`` return False (the FMU ends the simulation).
"""

import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real

_IN, _OUT, _PAR = Fmi2Causality.input, Fmi2Causality.output, Fmi2Causality.parameter


class ThirdPartyCar(Fmi2Slave):
    author = "test suite"
    description = "Quarter car (third-party naming, deflection in mm)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.SprungMass = 317.5
        self.UnsprungMass = 45.4
        self.SpringRate = 20000.0
        self.TireRate = 192000.0
        self.DampingRate = 1600.0
        self.SubStep = 1e-4
        self.FailAt = -1.0
        self.FailMode = 0
        self.RoadHeight = 0.0
        self.DamperForceIn = 0.0
        self.x = [0.0, 0.0, 0.0, 0.0]  # zs, vs, zu, vu
        self.failed = False
        for name in ("SprungMass", "UnsprungMass", "SpringRate", "TireRate", "DampingRate",
                     "SubStep", "FailAt"):
            self.register_variable(Real(name, causality=_PAR, variability=Fmi2Variability.tunable))
        self.register_variable(Integer("FailMode", causality=_PAR,
                                       variability=Fmi2Variability.tunable))
        self.register_variable(Real("RoadHeight", causality=_IN))
        self.register_variable(Real("DamperForceIn", causality=_IN))
        outputs = {
            "BodyAcceleration": lambda: self._acc()[0],
            "WheelAcceleration": lambda: self._acc()[1],
            "DeflectionMM": lambda: 1000.0 * (self.x[0] - self.x[2]),
            "DeflectionRate": lambda: self.x[1] - self.x[3],
            "BodySpeed": lambda: self.x[1],
            "WheelSpeed": lambda: self.x[3],
            "TireCompressionForce": lambda: -self.TireRate * (self.x[2] - self.RoadHeight),
            "DamperForce": lambda: self._acc()[2],
        }
        for name, getter in outputs.items():
            self.register_variable(Real(name, causality=_OUT, getter=self._guard(getter)))

    def _guard(self, getter):
        return lambda: math.nan if self.failed else getter()

    def _deriv(self, x):
        zs, vs, zu, vu = x
        fd = self.DampingRate * (vs - vu) + self.DamperForceIn
        fs = self.SpringRate * (zs - zu)
        ft = self.TireRate * (zu - self.RoadHeight)
        return [vs, (-fs - fd) / self.SprungMass, vu, (fs - ft + fd) / self.UnsprungMass]

    def _acc(self):
        d = self._deriv(self.x)
        fd = self.DampingRate * (self.x[1] - self.x[3]) + self.DamperForceIn
        return d[1], d[3], fd

    def do_step(self, current_time, step_size):
        n = max(1, math.ceil(step_size / self.SubStep - 1e-9))
        h = step_size / n
        x = self.x
        for _ in range(n):
            k1 = self._deriv(x)
            k2 = self._deriv([a + 0.5 * h * b for a, b in zip(x, k1, strict=True)])
            k3 = self._deriv([a + 0.5 * h * b for a, b in zip(x, k2, strict=True)])
            k4 = self._deriv([a + h * b for a, b in zip(x, k3, strict=True)])
            x = [a + h / 6.0 * (b + 2.0 * c + 2.0 * d + e)
                 for a, b, c, d, e in zip(x, k1, k2, k3, k4, strict=True)]
        self.x = x
        t_end = current_time + step_size
        if self.FailAt >= 0.0 and t_end >= self.FailAt - 1e-12:
            if self.FailMode == 1:
                self.failed = True
            elif self.FailMode == 2:
                return False

        return True
