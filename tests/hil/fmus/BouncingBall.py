"""A bouncing ball as the Modelica and FMI examples have it (Reference-FMUs' BouncingBall):
PythonFMU, FMI 2.0 co-simulation. A plant whose first samples lie outside the ranges of the
bench's Sensors frame and of the ECU: its height starts at ``h0`` = 1 m.

Height ``h`` [m] and velocity ``v`` [m/s] under gravity ``g``, a bounce reverses the velocity
with the restitution ``e`` (an impact within a step is placed exactly: the flight is a
parabola). ``der_v`` is the acceleration -g; ``a_step`` is the mean acceleration over the last
step (the velocity change / h), 0 before the first step: an output some exporters compute
only in a step.
"""

import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

_OUT, _PAR = Fmi2Causality.output, Fmi2Causality.parameter


class BouncingBall(Fmi2Slave):
    author = "test suite"
    description = "Bouncing ball (height from 1 m, restitution 0.7)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.h0 = 1.0
        self.g = 9.81
        self.e = 0.7
        self.h = self.h0
        self.v = 0.0
        self.der_v = -self.g
        self.a_step = 0.0
        for name in ("h0", "g", "e"):
            self.register_variable(Real(name, causality=_PAR, variability=Fmi2Variability.fixed))
        for name in ("h", "v", "der_v", "a_step"):
            self.register_variable(Real(name, causality=_OUT))

    def exit_initialization_mode(self):
        self.h, self.v, self.der_v = self.h0, 0.0, -self.g

    def do_step(self, current_time, step_size):
        v_start, left = self.v, step_size
        while left > 0.0:
            if self.h <= 0.0 and abs(self.v) < 1e-6:  # at rest on the ground
                self.h, self.v = 0.0, 0.0
                break
            # time to the ground along h + v t - g t^2 / 2 = 0 (the later root)
            hit = (self.v + math.sqrt(self.v * self.v + 2.0 * self.g * self.h)) / self.g
            if hit >= left:
                self.h += self.v * left - 0.5 * self.g * left * left
                self.v -= self.g * left
                break
            self.v = -self.e * (self.v - self.g * hit)
            self.h = 0.0
            left -= hit
        self.h = max(self.h, 0.0)
        self.a_step = (self.v - v_start) / step_size
        return True
