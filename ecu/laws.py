"""Semi-active suspension control laws: pure functions of measured signals, no I/O.

Every law is a :class:`ControlLaw`: it declares the signals it reads (``needs``) and
``demand(signals)`` returns the damping coefficient it wants, in [c_min, c_max] N s/m.

Signals (all SI; ``zs`` body, ``zu`` wheel, ``zr`` road, positive up):

============  ===========  =====
name          symbol       unit
============  ===========  =====
body_vel      zs'          m/s
wheel_vel     zu'          m/s
defl_vel      zs' - zu'    m/s
susp_defl     zs - zu      m
body_acc      zs''         m/s2
wheel_acc     zu''         m/s2
============  ===========  =====

The damper pushes the body with -c (zs' - zu') and the wheel with +c (zs' - zu').
A "product > 0" test is strict unless a law's docstring says otherwise: on the boundary
(a product exactly 0) the law picks c_min, except WV (eq. 3.2), whose boundary belongs to
c_max as the paper writes it.

``make_law(name, params, **options)`` builds a law by name; see :data:`LAW_NAMES`.
"""

from __future__ import annotations

import inspect
import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import Any, get_args, get_type_hints

from ecu.errors import ParameterError, UnknownLawError
from ecu.params import SuspensionParams

__all__ = [
    "LAW_NAMES",
    "SIGNAL_NAMES",
    "ControlLaw",
    "PassiveLaw",
    "SkyhookLaw",
    "GroundhookLaw",
    "HybridLaw",
    "AddLaw",
    "ShAddLaw",
    "WeakVoltageLaw",
    "WeakCurrentLaw",
    "MixedLaw",
    "make_law",
    "check_law_options",
    "law_option_types",
    "body_acc_invariant_frequencies",
    "first_invariant_frequency",
]

SIGNAL_NAMES: frozenset[str] = frozenset(
    {"body_vel", "wheel_vel", "defl_vel", "susp_defl", "body_acc", "wheel_acc"}
)

_MODES = ("on-off", "continuous")


class ControlLaw(ABC):
    """Interface of every control law.

    Attributes:
        name: the name ``make_law`` knows the law by.
        needs: the signal names ``demand`` reads (a subset of :data:`SIGNAL_NAMES`).
        params: the suspension parameters (for c_min / c_max and model-based defaults).
        fixed_current: None, or a coil current [A] the ECU must command instead of
            inverting the MR model (only the passive law with ``current=`` sets it).
    """

    name: str = ""
    needs: frozenset[str] = frozenset()
    fixed_current: float | None = None

    def __init__(self, params: SuspensionParams | None = None) -> None:
        self.params = params if params is not None else SuspensionParams()
        self._c_min = self.params.c_min
        self._c_max = self.params.c_max

    @abstractmethod
    def demand(self, signals: Mapping[str, float]) -> float:
        """Demanded damping coefficient [N s/m] within [c_min, c_max]."""

    def options(self) -> dict[str, float | str]:
        """The law's own options (e.g. SH-ADD's ``alpha`` [rad/s]), as it runs with them."""
        return {k: v for k, v in vars(self).items() if not k.startswith("_")
                and k != "params" and isinstance(v, int | float | str)}

    def _clip(self, c: float) -> float:
        if c < self._c_min:
            return self._c_min
        if c > self._c_max:
            return self._c_max
        return c

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"


def _check_mode(mode: str) -> str:
    if mode not in _MODES:
        raise ParameterError(f"mode must be one of {', '.join(_MODES)}; got {mode!r}")
    return mode


def _check_positive(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ParameterError(f"{name} must be a finite number > 0, got {value!r}")
    return value


class PassiveLaw(ControlLaw):
    """Passive damper: ``c = c_passive`` (or the option ``c``), whatever the signals.

    With ``current=I`` it stands for a passive MR damper held at a fixed coil current:
    the ECU then commands ``I`` directly (``fixed_current``) and reports ``c`` as demand.
    """

    name = "passive"
    needs = frozenset()

    def __init__(
        self,
        params: SuspensionParams | None = None,
        c: float | None = None,
        current: float | None = None,
    ) -> None:
        super().__init__(params)
        c = self.params.c_passive if c is None else float(c)
        if not (self._c_min <= c <= self._c_max):
            raise ParameterError(
                f"passive c = {c} N s/m is outside [c_min, c_max] = "
                f"[{self._c_min}, {self._c_max}]"
            )
        self.c = c
        if current is not None:
            current = float(current)
            if not (0.0 <= current <= self.params.i_max):
                raise ParameterError(
                    f"passive current = {current} A is outside [0, i_max = {self.params.i_max}]"
                )
            self.fixed_current = current

    def demand(self, signals: Mapping[str, float]) -> float:
        return self.c


class SkyhookLaw(ControlLaw):
    """Sky-hook (Karnopp et al. 1974): imitate a damper from the body to the sky.

    on-off:     c = c_max if zs' (zs' - zu') > 0 else c_min
    continuous: c = clip(c_sky zs' / (zs' - zu')) if zs' (zs' - zu') > 0 else c_min,
                i.e. the damper force -c (zs' - zu') equals the sky-hook force -c_sky zs'
                where it can (default c_sky = c_max).
    """

    name = "skyhook"
    needs = frozenset({"body_vel", "defl_vel"})

    def __init__(
        self,
        params: SuspensionParams | None = None,
        mode: str = "on-off",
        c_sky: float | None = None,
    ) -> None:
        super().__init__(params)
        self.mode = _check_mode(mode)
        self.c_sky = _check_positive("c_sky", self._c_max if c_sky is None else c_sky)

    def demand(self, signals: Mapping[str, float]) -> float:
        vs = signals["body_vel"]
        vr = signals["defl_vel"]
        if vs * vr > 0.0:
            if self.mode == "on-off":
                return self._c_max
            return self._clip(self.c_sky * vs / vr)
        return self._c_min


class GroundhookLaw(ControlLaw):
    """Ground-hook (Valasek et al. 1997): imitate a damper from the wheel to the ground.

    on-off:     c = c_max if -zu' (zs' - zu') > 0 else c_min
    continuous: c = clip(-c_gnd zu' / (zs' - zu')) if -zu' (zs' - zu') > 0 else c_min,
                i.e. the damper force on the wheel +c (zs' - zu') equals -c_gnd zu'
                where it can (default c_gnd = c_max).
    """

    name = "groundhook"
    needs = frozenset({"wheel_vel", "defl_vel"})

    def __init__(
        self,
        params: SuspensionParams | None = None,
        mode: str = "on-off",
        c_gnd: float | None = None,
    ) -> None:
        super().__init__(params)
        self.mode = _check_mode(mode)
        self.c_gnd = _check_positive("c_gnd", self._c_max if c_gnd is None else c_gnd)

    def demand(self, signals: Mapping[str, float]) -> float:
        vu = signals["wheel_vel"]
        vr = signals["defl_vel"]
        if -vu * vr > 0.0:
            if self.mode == "on-off":
                return self._c_max
            return self._clip(-self.c_gnd * vu / vr)
        return self._c_min


class HybridLaw(ControlLaw):
    """Hybrid sky-hook / ground-hook (Ahmadian 2004), weight w in [0, 1] (default 0.5).

    With S = [zs' (zs' - zu') > 0] and G = [-zu' (zs' - zu') > 0] (1 if true, else 0):

    on-off:     c = c_min + (c_max - c_min) (w S + (1 - w) G)
    continuous: c = clip(gain (w S zs' - (1 - w) G zu') / (zs' - zu')) if S or G else c_min
                (default gain = c_max).

    w = 1 is the sky-hook law, w = 0 the ground-hook law.
    """

    name = "hybrid"
    needs = frozenset({"body_vel", "wheel_vel", "defl_vel"})

    def __init__(
        self,
        params: SuspensionParams | None = None,
        weight: float = 0.5,
        mode: str = "on-off",
        gain: float | None = None,
    ) -> None:
        super().__init__(params)
        weight = float(weight)
        if not (0.0 <= weight <= 1.0):
            raise ParameterError(f"hybrid weight must be in [0, 1], got {weight!r}")
        self.weight = weight
        self.mode = _check_mode(mode)
        self.gain = _check_positive("gain", self._c_max if gain is None else gain)

    def demand(self, signals: Mapping[str, float]) -> float:
        vs = signals["body_vel"]
        vu = signals["wheel_vel"]
        vr = signals["defl_vel"]
        sky = vs * vr > 0.0
        gnd = -vu * vr > 0.0
        w = self.weight
        if self.mode == "on-off":
            return self._c_min + (self._c_max - self._c_min) * (w * sky + (1.0 - w) * gnd)
        if not (sky or gnd):
            return self._c_min
        force = self.gain * (w * vs * sky - (1.0 - w) * vu * gnd)
        return self._clip(force / vr)


class AddLaw(ControlLaw):
    """Acceleration-driven damper, ADD (Savaresi et al. 2004, 2005).

    c = c_max if zs'' (zs' - zu') > 0 else c_min

    (the damper force -c (zs' - zu') then opposes the body acceleration).
    """

    name = "add"
    needs = frozenset({"body_acc", "defl_vel"})

    def demand(self, signals: Mapping[str, float]) -> float:
        if signals["body_acc"] * signals["defl_vel"] > 0.0:
            return self._c_max
        return self._c_min


class ShAddLaw(ControlLaw):
    """Mixed sky-hook / ADD, SH-ADD (Savaresi and Spelta 2006, 2007), crossover alpha [rad/s].

    c = c_max if  (zs''^2 - alpha^2 zs'^2 <= 0  and  zs'  (zs' - zu') > 0)
               or (zs''^2 - alpha^2 zs'^2 >  0  and  zs'' (zs' - zu') > 0)
    c = c_min otherwise.

    Below alpha (|zs''| <= alpha |zs'|: slow body motion) it acts as on-off sky-hook,
    above as ADD. The default alpha is the first invariant point of the passive
    body-acceleration response, :func:`first_invariant_frequency` (10.19 rad/s = 1.62 Hz
    for Table 2).
    """

    name = "sh-add"
    needs = frozenset({"body_acc", "body_vel", "defl_vel"})

    def __init__(self, params: SuspensionParams | None = None, alpha: float | None = None):
        super().__init__(params)
        if alpha is None:
            alpha = first_invariant_frequency(self.params)
        self.alpha = _check_positive("alpha", alpha)
        self.alpha2 = self.alpha * self.alpha  # [1/s2]

    def demand(self, signals: Mapping[str, float]) -> float:
        acc = signals["body_acc"]
        vs = signals["body_vel"]
        vr = signals["defl_vel"]
        # below the crossover: sky-hook; above: ADD
        low_freq = acc * acc - self.alpha2 * vs * vs <= 0.0
        on = vs * vr > 0.0 if low_freq else acc * vr > 0.0
        return self._c_max if on else self._c_min


class WeakVoltageLaw(ControlLaw):
    """Weak voltage, WV (paper eq. 3.2).

    c = c_max if zs' (zs' - zu') >= 0 else c_min

    Written out this is the classical on-off sky-hook law (only the boundary, a product
    exactly 0, goes to c_max here, as eq. 3.2 writes it).
    """

    name = "wv"
    needs = frozenset({"body_vel", "defl_vel"})

    def demand(self, signals: Mapping[str, float]) -> float:
        if signals["body_vel"] * signals["defl_vel"] >= 0.0:
            return self._c_max
        return self._c_min


def _weak_current(c_min: float, c_max: float, ks: float, x: float, v: float) -> float:
    """Eq. 3.6 with x = zs - zu [m], v = zs' - zu' [m/s]; see :class:`WeakCurrentLaw`."""
    if x * v > 0.0:
        return c_min
    # Here x v <= 0, so r = -ks x / v = ks |x| / |v| >= 0; compare without dividing.
    num = ks * abs(x)
    den = abs(v)
    if num < c_min * den:
        return c_min
    if num > c_max * den:
        return c_max
    if den == 0.0:  # x = v = 0: the 0/0 case; P_C2 = 0 for every c
        return c_min
    return num / den


class WeakCurrentLaw(ControlLaw):
    """Weak current, WC (paper eq. 3.6), with r = -ks (zs - zu) / (zs' - zu'):

    c = c_min  if (zs - zu)(zs' - zu') > 0 or r < c_min
    c = c_max  if r > c_max
    c = r      otherwise

    Unsaturated, the damper force -c (zs' - zu') = ks (zs - zu) cancels the spring force
    -ks (zs - zu) on the body, so the body power P_C2 = ms zs'' zs' is zero.

    Degenerate zs' = zu' (no division is ever made by zero; the tests compare
    ks |zs - zu| with c |zs' - zu'| instead):
      * zs - zu != 0: r tends to +inf from the side where the first clause does not hold,
        so c = c_max (the limit; at that instant the damper force is 0 for every c anyway);
      * zs - zu = 0 as well: 0/0, P_C2 = 0 whatever c is; c = c_min (the soft default).
    """

    name = "wc"
    needs = frozenset({"susp_defl", "defl_vel"})

    def demand(self, signals: Mapping[str, float]) -> float:
        return _weak_current(
            self._c_min, self._c_max, self.params.ks, signals["susp_defl"], signals["defl_vel"]
        )


class MixedLaw(ControlLaw):
    """Mixed WV / WC (paper eq. 3.9).

    c = c_WV (eq. 3.2) if zs'^2 - zu'^2 >= 0
    c = c_WC (eq. 3.6) if zs'^2 - zu'^2 <  0

    zs'^2 - zu'^2 = (zs' - zu')(zs' + zu') is the sign of the power the damper sends to
    the body minus the power it sends to the wheel (eq. 3.8).
    """

    name = "mixed"
    needs = frozenset({"body_vel", "wheel_vel", "defl_vel", "susp_defl"})

    def demand(self, signals: Mapping[str, float]) -> float:
        vs = signals["body_vel"]
        vu = signals["wheel_vel"]
        vr = signals["defl_vel"]
        if vs * vs - vu * vu >= 0.0:
            return self._c_max if vs * vr >= 0.0 else self._c_min
        return _weak_current(self._c_min, self._c_max, self.params.ks, signals["susp_defl"], vr)


_LAWS: dict[str, type[ControlLaw]] = {
    law.name: law
    for law in (
        PassiveLaw,
        SkyhookLaw,
        GroundhookLaw,
        HybridLaw,
        AddLaw,
        ShAddLaw,
        WeakVoltageLaw,
        WeakCurrentLaw,
        MixedLaw,
    )
}

LAW_NAMES: tuple[str, ...] = tuple(_LAWS)


def law_option_types(name: str) -> dict[str, type]:
    """The options the law ``name`` takes and the type of each (``float`` or ``str``), read
    from its constructor: ``law_option_types("sh-add") == {"alpha": float}``."""
    cls = _law_class(name)
    hints = get_type_hints(cls.__init__)
    out = {}
    for option in inspect.signature(cls.__init__).parameters:
        if option in ("self", "params"):
            continue
        kinds = get_args(hints.get(option)) or (hints.get(option),)
        out[option] = float if float in kinds else str
    return out


def check_law_options(name: str, options: Mapping[str, Any]) -> dict[str, float | str]:
    """``options`` of the law ``name`` converted to their types; :class:`ParameterError` (one
    line) for an option the law does not take (naming those it takes) or a value of the
    wrong type (naming the type)."""
    types = law_option_types(name)
    out: dict[str, float | str] = {}
    for option, value in options.items():
        if option not in types:
            valid = ", ".join(types) if types else "none"
            raise ParameterError(f"control law {name!r} has no option {option!r}; its "
                                 f"options: {valid}")
        if types[option] is float:
            try:
                out[option] = float(value)
            except (TypeError, ValueError):
                raise ParameterError(f"option {option!r} of control law {name!r} takes a "
                                     f"number, got {value!r}") from None
        else:
            out[option] = str(value)
    return out


def _law_class(name: str) -> type[ControlLaw]:
    try:
        return _LAWS[name]
    except (KeyError, TypeError):
        raise UnknownLawError(
            f"unknown control law {name!r}; valid names: {', '.join(LAW_NAMES)}"
        ) from None


def make_law(name: str, params: SuspensionParams | None = None, **options: Any) -> ControlLaw:
    """Build the control law called ``name`` (one of :data:`LAW_NAMES`).

    ``options`` go to the law's constructor, e.g. ``make_law("skyhook", p, mode="continuous")``,
    ``make_law("sh-add", p, alpha=12.0)``, ``make_law("passive", p, c=2000.0)``, checked and
    converted by :func:`check_law_options`. An option a law does not take, or a value of the
    wrong type or range, raises :class:`ParameterError`.
    """
    cls = _law_class(name)
    return cls(params, **check_law_options(name, options))


def body_acc_invariant_frequencies(params: SuspensionParams) -> tuple[float, ...]:
    """Frequencies [rad/s] where |zs''/zr (jw)| of the passive quarter car is the same for all c.

    With D(s) = ms mu s^4 + c (ms+mu) s^3 + (ms (ks+ku) + mu ks) s^2 + c ku s + ks ku,
    H_acc(s) = s^2 ku (c s + ks) / D(s). At s = jw, D = A(w) + j c B(w) with
    A = ms mu w^4 - (ms (ks+ku) + mu ks) w^2 + ks ku and B = w (ku - (ms+mu) w^2), so

        |H_acc|^2 = w^4 ku^2 (ks^2 + c^2 w^2) / (A^2 + c^2 B^2),

    which is independent of c exactly where ks^2 / A^2 = w^2 / B^2, i.e. ks B = +-w A.
    With x = w^2 these are two polynomials:

        ks B =  w A:  ms mu x^2 - ms ku x = 0                          -> x = ku / mu
        ks B = -w A:  ms mu x^2 - (2 ms ks + ms ku + 2 mu ks) x + 2 ks ku = 0

    Returns the positive roots sqrt(x), sorted (about 10.19, 65.03, 71.6 rad/s for Table 2).
    """
    ms, mu, ks, ku = params.ms, params.mu, params.ks, params.ku
    roots = [ku / mu]
    a = ms * mu
    b = -(2.0 * ms * ks + ms * ku + 2.0 * mu * ks)
    c = 2.0 * ks * ku
    disc = b * b - 4.0 * a * c
    if disc >= 0.0:
        sq = math.sqrt(disc)
        q = -0.5 * (b - sq) if b < 0.0 else -0.5 * (b + sq)  # stable quadratic formula
        roots += [q / a, c / q]
    return tuple(sorted(math.sqrt(x) for x in roots if x > 0.0))


def first_invariant_frequency(params: SuspensionParams) -> float:
    """The lowest invariant point of the passive body-acceleration response [rad/s].

    The SH-ADD default crossover alpha: about 10.19 rad/s (1.62 Hz) for Table 2.
    See :func:`body_acc_invariant_frequencies` for the derivation.
    """
    return body_acc_invariant_frequencies(params)[0]
