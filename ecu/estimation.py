"""State estimation: the velocities the control laws need, from what a real ECU measures.

A real ECU measures body acceleration zs'' and wheel acceleration zu'' (accelerometers)
and suspension deflection zs - zu (a height sensor), once per tick. The laws need zs',
zu' and zs' - zu' as well. :class:`ComplementaryEstimator` makes them drift-free:

* **Deflection velocity** zs' - zu': a third-order complementary filter (a
  position/velocity/bias observer) fuses the integrated relative acceleration zs'' - zu''
  (good at high frequency) with the measured deflection (good at low frequency), and
  estimates the accelerometers' relative bias b on the way::

      e = defl - x,   x' = v + l1 e,   v' = (zs'' - zu'') - b + l2 e,   b' = -l3 e,
      poles (s^2 + 2 zeta wc s + wc^2)(s + wb)  (default fc = 2 Hz, zeta = 0.7, fb = 0.2 Hz)

  From (a = zs'' - zu'', defl) to v this is v = [s (s + l1) a + s (l2 s + l3) defl] / D,
  D = s^3 + l1 s^2 + l2 s + l3; with a = s^2 defl it gives v = s defl exactly (the two paths
  are complementary), so with clean sensors it has no error and no lag at any frequency,
  and a constant accelerometer bias gives no steady error at all (it settles in a few
  1 / wb); a bias drifting at r [m/s3] leaves the bounded error l1 r / l3.

* **Body velocity** zs': band-limited integration of zs'', i.e. the integral followed by
  a second-order high-pass (corner fh, default 0.02 Hz, damping zeta_h = 0.707)::

      zs'_est = s / (s^2 + 2 zeta_h wh s + wh^2) * zs''

  The first ``calibration_s`` seconds (default 1 s) are a zero-g calibration at
  standstill, as an ECU does before the car moves (the bench gives it that standstill,
  ``--standstill``): the body velocity is 0 and the high-pass is held in its steady state
  for the running mean of zs''; so a constant accelerometer bias gives no error at all and
  the sensor's noise leaves an offset of only rho_a / sqrt(2 dt N) / sqrt(N) (N samples),
  not that of one sample. A later reset (after a failsafe) keeps the calibration. A bias
  that appears later dies out with the time constant 1 / (zeta_h wh), 11 s by default; a
  bias drifting at r [m/s3] gives the bounded error r / wh^2. Below fh the
  absolute velocity cannot be
  known from accelerations alone, so the error is that of the high-pass, about
  2 zeta_h fh / f in amplitude at f >> fh. The corner is a trade-off: a class C road at
  10 m/s (whose spectrum is cut off at n00 v = 0.11 Hz) puts much of the body velocity
  below 0.5 Hz; fh = 0.02 Hz gives about 5 % RMS error there, 0.05 Hz about 12 %.

* **Wheel velocity** zu' = zs'_est - (zs' - zu')_est, so the three estimates always
  satisfy body_vel - wheel_vel = defl_vel exactly (the laws that use two of them see a
  consistent triple).

Integrations use the trapezoidal rule on consecutive samples, so an estimate belongs to
the instant of the newest sample (no half-tick lag).

Noise: white accelerometer noise of one-sided density rho_a and deflection-sensor noise
rho_x give velocity errors of variance (rho^2 / 2) int |H(j w)|^2 dw / 2 pi through the
transfer functions above; for the body velocity that is rho_a^2 / (8 zeta_h wh)
(:func:`noise_bound` computes all three; docs/sensors.md tables them for the presets).

:class:`IdealEstimator` passes the true velocities the plant sends (``--sensors ideal``),
for reproducing the paper's idealised simulation.
"""

from __future__ import annotations

import dataclasses
import math
from abc import ABC, abstractmethod
from collections.abc import Mapping

import numpy as np

from can_protocol.signals import SENSOR_SIGNALS, TRUE_VEL_SIGNALS
from ecu.errors import MeasurementError, ParameterError, UnknownEstimatorError

__all__ = [
    "ESTIMATOR_KINDS",
    "Estimator",
    "ComplementaryEstimator",
    "IdealEstimator",
    "ObserverParams",
    "ObserverState",
    "make_estimator",
    "noise_bound",
    "observer_gains",
]

_SENSED = SENSOR_SIGNALS
_TRUE_VELS = TRUE_VEL_SIGNALS


def _read(measurement: Mapping[str, float], names: tuple[str, ...]) -> list[float]:
    values = []
    for name in names:
        try:
            value = float(measurement[name])
        except KeyError:
            raise MeasurementError(f"measurement has no {name!r}") from None
        except (TypeError, ValueError):
            raise MeasurementError(f"{name} is not a number: {measurement[name]!r}") from None
        if not math.isfinite(value):
            raise MeasurementError(f"{name} is not finite: {value!r}")
        values.append(value)
    return values


class Estimator(ABC):
    """Interface: turn one tick's measurement into the six signals of :mod:`ecu.laws`.

    Attributes:
        kind: the name :func:`make_estimator` knows it by.
        needs: the measurement keys :meth:`update_from` reads.
    """

    kind: str = ""
    needs: frozenset[str] = frozenset(_SENSED)

    @abstractmethod
    def update(
        self, body_acc: float, wheel_acc: float, susp_defl: float, dt: float
    ) -> dict[str, float]:
        """Take one tick's samples (m/s2, m/s2, m; dt in s) and return all six signals:
        body_vel, wheel_vel, defl_vel [m/s], susp_defl [m], body_acc, wheel_acc [m/s2]."""

    def update_from(self, measurement: Mapping[str, float], dt: float) -> dict[str, float]:
        """:meth:`update` from a mapping; checks presence and finiteness first
        (raises :class:`MeasurementError` and leaves the state untouched)."""
        body_acc, wheel_acc, susp_defl = _read(measurement, _SENSED)
        return self.update(body_acc, wheel_acc, susp_defl, dt)

    @abstractmethod
    def reset(self) -> None:
        """Forget all state (the next update starts afresh)."""


@dataclasses.dataclass(frozen=True)
class ObserverParams:
    """The gains of a :class:`ComplementaryEstimator`: the deflection observer's l1 [1/s],
    l2 [1/s2], l3 [1/s3], the high-pass's h1 [1/s], h2 [1/s2], the calibration [s]."""

    l1: float
    l2: float
    l3: float
    h1: float
    h2: float
    calibration_s: float


@dataclasses.dataclass
class ObserverState:
    """Everything a :class:`ComplementaryEstimator` remembers between ticks (SI units):
    whether it has a first sample, the time since it [s], the deflection x [m], its
    velocity v [m/s], the bias b [m/s2], the high-pass's p [m] and w [m/s], the previous
    relative and body accelerations [m/s2], the calibrated zero-g level [m/s2] (None while
    calibrating) and the calibration's running sum [m/s2] and count."""

    started: bool
    elapsed: float
    x: float
    v: float
    b: float
    p: float
    w: float
    a_rel: float
    a_body: float
    offset: float | None
    cal_sum: float
    cal_n: int


class ComplementaryEstimator(Estimator):
    """Drift-free velocity estimator (see the module docstring for the filters).

    Args:
        defl_crossover: complementary-filter crossover fc [Hz] between integrated
            relative acceleration (above) and the deflection sensor (below).
        defl_damping: damping ratio zeta of that filter [-].
        bias_cutoff: pole fb [Hz] of the relative-acceleration bias estimate.
        calibration_s: standstill zero-g calibration at the start [s] (0: none, the
            high-pass starts at rest on the first sample).
        hp_cutoff: corner fh [Hz] of the band-limited integration of zs''.
        hp_damping: damping ratio zeta_h of that high-pass [-].
    """

    kind = "complementary"

    def __init__(
        self,
        defl_crossover: float = 2.0,
        defl_damping: float = 0.7,
        hp_cutoff: float = 0.02,
        hp_damping: float = 0.707,
        bias_cutoff: float = 0.2,
        calibration_s: float = 1.0,
    ) -> None:
        if not (math.isfinite(calibration_s) and calibration_s >= 0.0):
            raise ParameterError(f"calibration_s must be >= 0 s, got {calibration_s!r}")
        for name, value in (
            ("defl_crossover", defl_crossover),
            ("defl_damping", defl_damping),
            ("bias_cutoff", bias_cutoff),
            ("hp_cutoff", hp_cutoff),
            ("hp_damping", hp_damping),
        ):
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(f"{name} must be a finite number > 0, got {value!r}")
        self._l1, self._l2, self._l3 = observer_gains(defl_crossover, defl_damping,
                                                      bias_cutoff)
        wh = 2.0 * math.pi * hp_cutoff
        self._h1 = 2.0 * hp_damping * wh
        self._h2 = wh * wh
        self.defl_crossover = defl_crossover
        self.defl_damping = defl_damping
        self.hp_cutoff = hp_cutoff
        self.hp_damping = hp_damping
        self.bias_cutoff = bias_cutoff
        self.calibration_s = calibration_s
        self._offset: float | None = None  # calibrated zero-g level of zs'' [m/s2]
        self._cal_sum = 0.0
        self._cal_n = 0
        self.reset()

    def reset(self) -> None:
        self._started = False
        self._elapsed = 0.0  # [s] since the first sample
        self._x = 0.0  # deflection estimate [m]
        self._v = 0.0  # deflection velocity estimate [m/s]
        self._b = 0.0  # relative-acceleration bias estimate [m/s2]
        self._p = 0.0  # high-pass integrator: band-limited body position [m]
        self._w = 0.0  # band-limited body velocity [m/s]
        self._a_rel = 0.0
        self._a_body = 0.0

    def params(self) -> ObserverParams:
        """The gains (what a compiled twin is built from)."""
        return ObserverParams(self._l1, self._l2, self._l3, self._h1, self._h2,
                              self.calibration_s)

    def state(self) -> ObserverState:
        """A copy of the state (see :meth:`load_state`)."""
        return ObserverState(self._started, self._elapsed, self._x, self._v, self._b,
                             self._p, self._w, self._a_rel, self._a_body, self._offset,
                             self._cal_sum, self._cal_n)

    def load_state(self, state: ObserverState) -> None:
        """Go on from ``state`` (one :meth:`state` gave, here or in a compiled twin)."""
        (self._started, self._elapsed, self._x, self._v, self._b, self._p, self._w,
         self._a_rel, self._a_body, self._offset, self._cal_sum, self._cal_n) = (
            dataclasses.astuple(state))

    def update(
        self, body_acc: float, wheel_acc: float, susp_defl: float, dt: float
    ) -> dict[str, float]:
        a_rel = body_acc - wheel_acc
        if not self._started:
            self._started = True
            self._x = susp_defl
            self._calibrate(body_acc)
        elif dt > 0.0:
            self._elapsed += dt
            # deflection observer: trapezoidal prediction, then correction by the sensor
            v_pred = self._v + 0.5 * dt * (self._a_rel + a_rel) - dt * self._b
            x_pred = self._x + 0.5 * dt * (self._v + v_pred)
            err = susp_defl - x_pred
            self._x = x_pred + self._l1 * dt * err
            self._v = v_pred + self._l2 * dt * err
            self._b -= self._l3 * dt * err
            # band-limited integration of the body acceleration (semi-implicit)
            if self._offset is None and self._elapsed < self.calibration_s:
                self._calibrate(body_acc)
            else:
                if self._offset is None:
                    self._offset = self._cal_sum / self._cal_n
                a_mid = 0.5 * (self._a_body + body_acc)
                self._w += dt * (a_mid - self._h1 * self._w - self._h2 * self._p)
                self._p += dt * self._w
        self._a_rel = a_rel
        self._a_body = body_acc
        return {
            "body_vel": self._w,
            "wheel_vel": self._w - self._v,
            "defl_vel": self._v,
            "susp_defl": susp_defl,
            "body_acc": body_acc,
            "wheel_acc": wheel_acc,
        }

    def _calibrate(self, body_acc: float) -> None:
        """Standstill: the high-pass held at rest on the mean zero-g level so far (or on the
        level of an earlier calibration, after a reset)."""
        if self._offset is None:
            self._cal_sum += body_acc
            self._cal_n += 1
            level = self._cal_sum / self._cal_n
        else:
            level = self._offset
        self._p = level / self._h2
        self._w = 0.0


def observer_gains(fc: float, zeta: float, fb: float) -> tuple[float, float, float]:
    """l1, l2, l3 of the deflection observer with poles (s^2 + 2 zeta wc s + wc^2)(s + wb),
    wc = 2 pi fc, wb = 2 pi fb [Hz]."""
    wc, wb = 2.0 * math.pi * fc, 2.0 * math.pi * fb
    return 2.0 * zeta * wc + wb, wc * wc + 2.0 * zeta * wc * wb, wc * wc * wb


def noise_bound(estimator: ComplementaryEstimator, rho_body: float, rho_wheel: float,
                rho_defl: float) -> dict[str, float]:
    """RMS velocity errors [m/s] that white sensor noise of one-sided densities rho_body,
    rho_wheel [m/s2/sqrt(Hz)] and rho_defl [m/sqrt(Hz)] cause, from the continuous filters
    (the discrete ones at 1 kHz agree within a few per cent)."""
    l1, l2, l3 = estimator._l1, estimator._l2, estimator._l3
    w = np.concatenate([[0.0], np.geomspace(1e-5, 1e6, 400_001)])
    s = 1j * w
    d = s**3 + l1 * s**2 + l2 * s + l3
    h_acc = s * (s + l1) / d  # relative acceleration -> defl_vel
    h_defl = s * (l2 * s + l3) / d  # deflection -> defl_vel
    h_body = s / (s**2 + estimator._h1 * s + estimator._h2)  # body acc -> body_vel

    def gain(h: np.ndarray) -> float:  # int |H|^2 dw / 2 pi over the whole axis
        return float(np.trapezoid(np.abs(h) ** 2, w) / np.pi)

    defl = 0.5 * ((rho_body**2 + rho_wheel**2) * gain(h_acc) + rho_defl**2 * gain(h_defl))
    body = 0.5 * rho_body**2 * gain(h_body)
    # wheel_vel = body_vel - defl_vel: the body accelerometer's noise enters both
    h_wb = h_body - h_acc
    wheel = 0.5 * (rho_body**2 * gain(h_wb) + rho_wheel**2 * gain(h_acc)
                   + rho_defl**2 * gain(h_defl))
    return {"body_vel": math.sqrt(body), "defl_vel": math.sqrt(defl),
            "wheel_vel": math.sqrt(wheel)}


class IdealEstimator(Estimator):
    """Pass-through of the true velocities the plant sends (``--sensors ideal``).

    :meth:`update` needs them as keyword arguments; :meth:`update_from` reads them from
    the measurement (keys body_vel, wheel_vel, defl_vel).
    """

    kind = "ideal"
    needs = frozenset(_SENSED + _TRUE_VELS)

    def update(
        self,
        body_acc: float,
        wheel_acc: float,
        susp_defl: float,
        dt: float,
        *,
        body_vel: float | None = None,
        wheel_vel: float | None = None,
        defl_vel: float | None = None,
    ) -> dict[str, float]:
        if body_vel is None or wheel_vel is None or defl_vel is None:
            raise MeasurementError(
                "the ideal estimator needs the true body_vel, wheel_vel and defl_vel"
            )
        return {
            "body_vel": body_vel,
            "wheel_vel": wheel_vel,
            "defl_vel": defl_vel,
            "susp_defl": susp_defl,
            "body_acc": body_acc,
            "wheel_acc": wheel_acc,
        }

    def update_from(self, measurement: Mapping[str, float], dt: float) -> dict[str, float]:
        body_acc, wheel_acc, susp_defl, body_vel, wheel_vel, defl_vel = _read(
            measurement, _SENSED + _TRUE_VELS
        )
        return self.update(body_acc, wheel_acc, susp_defl, dt, body_vel=body_vel,
                           wheel_vel=wheel_vel, defl_vel=defl_vel)

    def reset(self) -> None:
        """Nothing to forget."""


_KINDS: dict[str, type[Estimator]] = {
    ComplementaryEstimator.kind: ComplementaryEstimator,
    IdealEstimator.kind: IdealEstimator,
}
ESTIMATOR_KINDS: tuple[str, ...] = tuple(_KINDS)


def make_estimator(kind: str = "complementary", **options: float) -> Estimator:
    """Build an estimator: ``"complementary"`` (real sensors) or ``"ideal"`` (true velocities).

    ``options`` go to the constructor (e.g. ``hp_cutoff=0.03``).
    """
    try:
        cls = _KINDS[kind]
    except (KeyError, TypeError):
        raise UnknownEstimatorError(
            f"unknown estimator {kind!r}; valid kinds: {', '.join(ESTIMATOR_KINDS)}"
        ) from None
    try:
        return cls(**options)
    except TypeError as exc:
        raise ParameterError(f"bad option for estimator {kind!r}: {exc}") from None
