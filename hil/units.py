"""The units the bench reads, in every input file and in an FMU, and conversion between them.

One table for the whole project: road CSV headers (``z [mm]``), sensor model files
(``bias = "20 mg"``), mapping and system files (``unit = "mm"``, ``BodyMass = "317.5 kg"``)
and the units an FMU declares all go through :func:`parse_unit`.

A unit is a factor to SI and the exponents of kg, m, s and A; two units are compatible when
their exponents agree. A unit is written as atoms joined by ``/`` (divide) and ``.``, ``*``,
``·`` or a space (multiply), each atom with an optional power (``s2``, ``s^2``, ``s²``,
``s-1``), and ``sqrt(...)`` or ``√`` for a square root (noise densities: ``ug/sqrt(Hz)``,
``m/s2/√Hz``); parentheses group. The atoms are lengths (m, km, cm, mm, um), times (s, ms,
us, min, h), frequencies (Hz, kHz), accelerations as multiples of standard gravity (``g`` =
9.80665 m/s2, ``mg``, ``ug``: the data sheet's milli-g and micro-g, not grams), forces (N,
kN), currents (A, mA), mass (kg) and ``1``. A unit the table does not know can still be used
when the FMU defines it in its ``UnitDefinitions`` with a ``BaseUnit`` (factor and SI
exponents).

>>> factor("mm", "m")
0.001
>>> factor("g", "m/s2")
9.80665
>>> round(quantity("150 ug/sqrt(Hz)", "m/s2/sqrt(Hz)"), 10)
0.0014709975
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from fractions import Fraction

from hil.errors import ConfigError

Dims = tuple[Fraction, Fraction, Fraction, Fraction]  # exponents of kg, m, s, A


def _dims(kg: int = 0, m: int = 0, s: int = 0, a: int = 0) -> Dims:
    return (Fraction(kg), Fraction(m), Fraction(s), Fraction(a))


@dataclass(frozen=True)
class Unit:
    """A unit: ``value_SI = factor * value`` with SI exponents ``dims`` (kg, m, s, A);
    ``exact`` is the factor as a fraction where it is one (so that ``10 us`` is 1e-05 s)."""

    name: str
    factor: float
    dims: tuple
    exact: Fraction | None = None

    def times(self, other: Unit, power: Fraction = Fraction(1)) -> Unit:
        """This unit times ``other`` to the ``power`` (a Fraction; -1 divides)."""
        dims = tuple(Fraction(a) + Fraction(b) * power
                     for a, b in zip(self.dims, other.dims, strict=True))
        exact = None
        if self.exact is not None and other.exact is not None:
            if other.exact == 1:
                exact = self.exact
            elif power.denominator == 1:
                exact = self.exact * other.exact ** int(power)
        return Unit(self.name, self.factor * other.factor ** float(power), dims, exact)


_NONE, _LENGTH, _TIME = _dims(), _dims(m=1), _dims(s=1)
_VEL, _ACC, _FREQ = _dims(m=1, s=-1), _dims(m=1, s=-2), _dims(s=-1)
_FORCE, _DAMP, _STIFF = _dims(1, 1, -2), _dims(1, 0, -1), _dims(1, 0, -2)
_MASS, _CURRENT = _dims(kg=1), _dims(a=1)
_G0 = Fraction("9.80665")  # standard gravity [m/s2]
#: The atoms units are made of: name -> (factor to SI, SI exponents).
_ATOMS: dict[str, tuple[Fraction, Dims]] = {
    "1": (Fraction(1), _NONE),
    "m": (Fraction(1), _LENGTH), "km": (Fraction(1000), _LENGTH),
    "cm": (Fraction(1, 100), _LENGTH), "mm": (Fraction(1, 1000), _LENGTH),
    "um": (Fraction(1, 10**6), _LENGTH),
    "s": (Fraction(1), _TIME), "ms": (Fraction(1, 1000), _TIME),
    "us": (Fraction(1, 10**6), _TIME), "min": (Fraction(60), _TIME),
    "h": (Fraction(3600), _TIME),
    "Hz": (Fraction(1), _FREQ), "kHz": (Fraction(1000), _FREQ),
    "g": (_G0, _ACC), "mg": (_G0 / 1000, _ACC), "ug": (_G0 / 10**6, _ACC),
    "N": (Fraction(1), _FORCE), "kN": (Fraction(1000), _FORCE),
    "A": (Fraction(1), _CURRENT), "mA": (Fraction(1, 1000), _CURRENT),
    "kg": (Fraction(1), _MASS),
}
_ONE = Unit("", 1.0, _NONE, Fraction(1))
#: Whole spellings that the grammar does not read (juxtaposed atoms, other names).
_SPELLINGS = {"": "1", "-": "1", "kph": "km/h", "km/hr": "km/h", "Ns/m": "N.s/m",
              "kNs/m": "kN.s/m", "Ns/mm": "N.s/mm", "G": "g", "g0": "g", "gn": "g",
              "sec": "s", "msec": "ms"}
#: Characters that stand for others (micro sign, superscripts, root sign).
_CHARACTERS = {"µ": "u", "μ": "u", "⁻¹": "^-1", "⁻²": "^-2", "²": "^2", "³": "^3", "·": ".",
               "√": "sqrt"}
_TOKEN = re.compile(r"\s*(?:(?P<sqrt>sqrt\()|(?P<open>\()|(?P<close>\))|(?P<op>[/.*])"
                    r"|(?P<atom>[A-Za-z]+|1)(?:\^?(?P<pow>-?\d+))?|(?P<bad>\S))")
_SI_NAMES = {_NONE: "1", _LENGTH: "m", _VEL: "m/s", _ACC: "m/s2", _FORCE: "N", _DAMP: "N.s/m",
             _STIFF: "N/m", _CURRENT: "A", _MASS: "kg", _TIME: "s", _FREQ: "Hz"}
_WORDS = {_NONE: "dimensionless", _LENGTH: "a length", _VEL: "a velocity",
          _ACC: "an acceleration", _FORCE: "a force", _DAMP: "a damping coefficient",
          _STIFF: "a stiffness", _CURRENT: "a current", _MASS: "a mass", _TIME: "a time",
          _FREQ: "a frequency"}


def _kind(tok: re.Match) -> str:
    """The kind of a token: sqrt, open, close, op, atom or bad."""
    return next(k for k in ("sqrt", "open", "close", "op", "atom", "bad") if tok.group(k))


def known_units() -> list[str]:
    """Names of the atoms of the table (units are made of them, e.g. ``mm/s``)."""
    return list(_ATOMS)


def _normal(name: str) -> str:
    text = name.strip()
    for old, new in _CHARACTERS.items():
        text = text.replace(old, new)
    text = re.sub(r"(?<![A-Za-z])rtHz", "sqrt(Hz)", text)
    text = re.sub(r"sqrt(?!\()([A-Za-z]+)", r"sqrt(\1)", text)  # √Hz -> sqrt(Hz)
    text = re.sub(r"\s*([/.*^()])\s*", r"\1", text)
    return _SPELLINGS.get(text, text)


class _Parser:
    """Reads a unit expression: ``term (op term)*``, a term being an atom with its power,
    ``sqrt(expr)`` or ``(expr)``."""

    def __init__(self, text: str) -> None:
        self.tokens = [m for m in _TOKEN.finditer(text) if m.group(0).strip()]
        self.i = 0

    def _peek(self) -> re.Match | None:
        return self.tokens[self.i] if self.i < len(self.tokens) else None

    def expr(self) -> Unit:
        unit = self.term()
        while (tok := self._peek()) is not None and _kind(tok) != "close":
            power = Fraction(1)
            if _kind(tok) == "op":
                self.i += 1
                power = Fraction(-1) if tok.group("op") == "/" else Fraction(1)
            unit = unit.times(self.term(), power)
        return unit

    def term(self) -> Unit:
        tok = self._peek()
        if tok is None:
            raise ValueError("ends early")
        self.i += 1
        if _kind(tok) in ("sqrt", "open"):
            inner = self.expr()
            close = self._peek()
            if close is None or _kind(close) != "close":
                raise ValueError("a parenthesis is not closed")
            self.i += 1
            return _ONE.times(inner, Fraction(1, 2) if _kind(tok) == "sqrt" else Fraction(1))
        if _kind(tok) != "atom" or tok.group("atom") not in _ATOMS:
            raise ValueError(f"'{tok.group(0).strip()}' is no unit")
        f, dims = _ATOMS[tok.group("atom")]
        return _ONE.times(Unit("", float(f), dims, f), Fraction(int(tok.group("pow") or 1)))


def parse_unit(name: str, definitions: dict[str, Unit] | None = None) -> Unit:
    """The unit called ``name``: from the table's atoms, else from the FMU's ``definitions``.

    Raises ConfigError naming the unit when neither knows it.
    """
    key = _normal(name)
    parser = _Parser(key)
    try:
        unit = parser.expr()
        if parser.i != len(parser.tokens):
            raise ValueError("a parenthesis closes nothing")
        return Unit(key, unit.factor, unit.dims, unit.exact)
    except ValueError:
        if definitions and name in definitions:
            return definitions[name]
    fmu = " or defined by the FMU with a BaseUnit" if definitions is not None else ""
    raise ConfigError(f"unknown unit '{name}'; units are made of {', '.join(known_units())} "
                      f"(e.g. mm, m/s2, ug/sqrt(Hz)){fmu}")


def compatible(a: Unit, b: Unit) -> bool:
    """Whether ``a`` and ``b`` measure the same quantity."""
    return tuple(map(Fraction, a.dims)) == tuple(map(Fraction, b.dims))


def factor(from_unit: str | Unit, to_unit: str | Unit,
           definitions: dict[str, Unit] | None = None, what: str = "") -> float:
    """The factor ``k`` with ``value_in_to = k * value_in_from``.

    ``what`` names the variable in the error raised for incompatible units.
    """
    a = from_unit if isinstance(from_unit, Unit) else parse_unit(from_unit, definitions)
    b = to_unit if isinstance(to_unit, Unit) else parse_unit(to_unit, definitions)
    return float(_ratio(a, b, what))


def _ratio(a: Unit, b: Unit, what: str) -> Fraction | float:
    """``a``'s factor over ``b``'s, exact where both are; ConfigError when incompatible."""
    if not compatible(a, b):
        label = f"'{what}' is in" if what else "unit"
        raise ConfigError(f"{label} {a.name} ({describe(a)}), which cannot be converted to "
                          f"{b.name} ({describe(b)}); give a unit of that quantity")
    if a.exact is not None and b.exact is not None:
        return a.exact / b.exact
    return a.factor / b.factor


_QUANTITY = re.compile(r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")


def split_quantity(text: str) -> tuple[str, str] | None:
    """``"20 mg"`` -> ``("20", "mg")``, ``"20"`` -> ``("20", "")``; None when ``text`` does
    not start with a number."""
    match = _QUANTITY.fullmatch(text)
    return (match.group(1), match.group(2)) if match else None


def quantity(value: object, unit: str | Unit, what: str = "") -> float:
    """``value`` in ``unit``: a number is taken as already in ``unit``; a text ``"20 mg"``
    is a number and its unit, converted. ConfigError (one line, starting with ``what``) for
    text that is not a number with a unit, an unknown unit or a unit of another quantity."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    target = unit if isinstance(unit, Unit) else parse_unit(unit)
    where = f"{what}: " if what else ""
    parts = split_quantity(value) if isinstance(value, str) else None
    if parts is None:
        raise ConfigError(f"{where}{value!r} is not a number or a number with a unit "
                          f"(e.g. 12 or \"12 {target.name}\")")
    number, unit_text = parts
    if not unit_text:
        return float(number)
    try:
        k = _ratio(parse_unit(unit_text), target, value)
        result = (float(Fraction(number) * k) if isinstance(k, Fraction)
                  else float(number) * k)
    except ConfigError as exc:
        raise ConfigError(f"{where}{exc}") from None
    except OverflowError:
        result = math.inf
    if not math.isfinite(result):
        raise ConfigError(f"{where}{value!r} is not finite in {target.name}")
    return result


def describe(u: Unit) -> str:
    """The quantity of ``u`` in words of SI, e.g. 'a length' for mm."""
    dims = tuple(map(Fraction, u.dims))
    if dims in _WORDS:
        return _WORDS[dims]
    return "SI " + _SI_NAMES.get(dims, ".".join(
        s if e == 1 else f"{s}{e}" for s, e in zip(("kg", "m", "s", "A"), dims, strict=True)
        if e))


def definitions_of(model_description: object) -> dict[str, Unit]:
    """The units an fmpy model description defines with a BaseUnit (FMI 2 and 3).

    Offsets (temperatures) are not supported and such units are left out.
    """
    out: dict[str, Unit] = {}
    for ud in getattr(model_description, "unitDefinitions", None) or []:
        bu = getattr(ud, "baseUnit", None)
        if bu is None or float(getattr(bu, "offset", 0.0) or 0.0) != 0.0:
            continue
        dims = _dims(*(int(getattr(bu, k, 0) or 0) for k in ("kg", "m", "s", "A")))
        others = any(int(getattr(bu, k, 0) or 0) for k in ("K", "mol", "cd", "rad"))
        if others:
            continue
        out[ud.name] = Unit(ud.name, float(getattr(bu, "factor", 1.0) or 1.0), dims)
    return out
