"""Polynomial MR damper model (paper eq. 4.1) and its inverse (eq. 4.2).

Forward model, for one hysteresis branch ("loop")::

    F = (a0 + a1 v + a2 v^2 + a3 v^3 + a4 v^4 + a5 v^5) / (v^2 + a6 v + a7)
    a_i = b_i I^2 + c_i I + d_i        (i = 0 .. 7)

F [N] damper force (positive along the piston velocity), v [m/s] piston (deflection)
velocity, I [A] coil current. The upper loop holds for negative piston acceleration,
the lower loop for positive (acc = 0 counts as lower).

Inverse: write F(I) = (Nb I^2 + Nc I + Nd) / (Db I^2 + Dc I + Dd) with

    Nb = sum_{i<=5} b_i v^i,  Db = b6 v + b7   (likewise Nc, Dc with c_i)
    Nd = sum_{i<=5} d_i v^i,  Dd = v^2 + d6 v + d7,

so F_d (v^2 + a6 v + a7) - sum a_i v^i = 0 (eq. 4.2) is the quadratic

    (F_d Db - Nb) I^2 + (F_d Dc - Nc) I + (F_d Dd - Nd) = 0.

Root choice: the candidates are the real roots of that quadratic, the currents where
F(I) has an extremum ((Nb Dc - Nc Db) I^2 + 2 (Nb Dd - Nd Db) I + (Nc Dd - Nd Dc) = 0),
and the ends 0 and I_max; those outside [0, I_max] are dropped, and the candidate whose
forward force is nearest the demand wins. So a reachable demand is met exactly, and a
demand the damper cannot give (wrong sign for v, or beyond the I_max force) maps to the
current of the nearest reachable force. The quadratic is solved in the cancellation-free
form q = -(B + sign(B) sqrt(B^2 - 4AC)) / 2, roots q / A and C / q, which also gives the
root -C / B of the degenerate linear case A = 0. Non-finite inputs give 0 A.

Velocity range: a fitted polynomial is only trusted where it was fitted (beyond it the
5th-order numerator soon bends the force the wrong way). With ``v_range = (v_lo, v_hi)``
(v_lo < 0 < v_hi, the characterized range) the model is continued outside it as the
equivalent damper through the origin, F(v) = F(v_e) v / v_e with v_e the nearer end:
the forward model does so, and the inverse solves for the demanded equivalent damping
F_d / v at v_e, so forward and inverse stay each other's inverse everywhere.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ecu.errors import CoefficientFileError, ParameterError

__all__ = ["DEFAULT_PATH", "FORMAT", "LoopCoefficients", "MRInverseModel", "model_from_arrays"]

DEFAULT_PATH = Path(__file__).resolve().parent / "data" / "mr_coefficients.json"
FORMAT = "ecu.mr_coefficients/1"
_N = 8  # coefficients a0 .. a7


@dataclass(frozen=True)
class LoopCoefficients:
    """b_i, c_i, d_i (i = 0..7) of one loop: a_i = b_i I^2 + c_i I + d_i (SI units)."""

    b: tuple[float, ...]
    c: tuple[float, ...]
    d: tuple[float, ...]

    def __post_init__(self) -> None:
        for name in ("b", "c", "d"):
            values = tuple(float(x) for x in getattr(self, name))
            if len(values) != _N:
                raise ParameterError(f"{name} needs {_N} coefficients, got {len(values)}")
            if not all(math.isfinite(x) for x in values):
                raise ParameterError(f"{name} has a non-finite coefficient")
            object.__setattr__(self, name, values)

    def a(self, current: float) -> tuple[float, ...]:
        """a_0 .. a_7 at ``current`` [A]."""
        i2 = current * current
        return tuple(
            b * i2 + c * current + d for b, c, d in zip(self.b, self.c, self.d, strict=True)
        )

    def as_array(self) -> np.ndarray:
        """Shape (3, 8): rows b, c, d."""
        return np.array([self.b, self.c, self.d])

    def to_dict(self) -> dict[str, list[float]]:
        return {"b": list(self.b), "c": list(self.c), "d": list(self.d)}

    @classmethod
    def from_array(cls, array: np.ndarray) -> LoopCoefficients:
        """From a (3, 8) array of rows b, c, d."""
        arr = np.asarray(array, dtype=float)
        if arr.shape != (3, _N):
            raise ParameterError(f"loop coefficients need shape (3, {_N}), got {arr.shape}")
        return cls(tuple(arr[0]), tuple(arr[1]), tuple(arr[2]))


def _horner5(r: tuple[float, ...], v: float) -> float:
    """r[0] + r[1] v + ... + r[5] v^5 by Horner's rule, from 0 (scalar)."""
    return (((((0.0 * v + r[5]) * v + r[4]) * v + r[3]) * v + r[2]) * v + r[1]) * v + r[0]


def _parts(coef: tuple[tuple[float, ...], ...], v: float) -> tuple[float, ...]:
    """(Nb, Nc, Nd, Db, Dc, Dd) at v for one loop (scalar)."""
    b, c, d = coef
    return (_horner5(b, v), _horner5(c, v), _horner5(d, v),
            b[6] * v + b[7], c[6] * v + c[7], v * v + d[6] * v + d[7])


def _quadratic_roots(a: float, b: float, c: float) -> tuple[float, ...]:
    """Real roots of a x^2 + b x + c = 0 (also the linear case a = 0), scalar."""
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        return ()
    q = -0.5 * (b + math.copysign(math.sqrt(disc), b))
    if a == 0.0:
        return (c / q,) if q != 0.0 else ()
    return (q / a, c / q) if q != 0.0 else (q / a,)


@dataclass(frozen=True)
class MRInverseModel:
    """Forward and inverse polynomial MR model with an upper and a lower loop.

    Attributes:
        upper: coefficients for negative piston acceleration.
        lower: coefficients for positive (or zero) piston acceleration.
        i_max: highest current [A]; the inverse returns currents in [0, i_max].
        v_range: (v_lo, v_hi) [m/s], the velocity range the coefficients were fitted on
            (outside it the model is continued as an equivalent damper), or None.
        meta: free-form provenance (rig settings, fit quality), kept in the file.
    """

    upper: LoopCoefficients
    lower: LoopCoefficients
    i_max: float = 3.5
    v_range: tuple[float, float] | None = None
    meta: Mapping[str, Any] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.i_max) and self.i_max > 0.0):
            raise ParameterError(f"i_max must be finite and > 0, got {self.i_max!r}")
        if self.v_range is not None:
            lo, hi = (float(x) for x in self.v_range)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < 0.0 < hi):
                raise ParameterError(f"v_range must be (v_lo < 0 < v_hi), got {self.v_range!r}")
            object.__setattr__(self, "v_range", (lo, hi))
        object.__setattr__(self, "_up", (self.upper.b, self.upper.c, self.upper.d))
        object.__setattr__(self, "_lo", (self.lower.b, self.lower.c, self.lower.d))
        object.__setattr__(self, "_arr", np.stack([self.upper.as_array(), self.lower.as_array()]))

    # ---------------------------------------------------------------- scalar (fast path)
    def force_scalar(self, current: float, v: float, acc: float) -> float:
        """Forward model F [N] at current [A], velocity v [m/s], acceleration acc [m/s2]."""
        scale = 1.0
        if self.v_range is not None:
            lo, hi = self.v_range
            if v > hi:
                scale, v = v / hi, hi
            elif v < lo:
                scale, v = v / lo, lo
        nb, nc, nd, db, dc, dd = _parts(self._up if acc < 0.0 else self._lo, v)
        return scale * (nb * current * current + nc * current + nd) / (
            db * current * current + dc * current + dd
        )

    def current_scalar(self, force_demand: float, v: float, acc: float) -> float:
        """Inverse model: current [A] in [0, i_max] whose force is nearest ``force_demand`` [N]."""
        if not (math.isfinite(force_demand) and math.isfinite(v) and math.isfinite(acc)):
            return 0.0
        f = force_demand
        if self.v_range is not None:
            lo, hi = self.v_range
            if v > hi:
                f, v = f * hi / v, hi
            elif v < lo:
                f, v = f * lo / v, lo
        nb, nc, nd, db, dc, dd = _parts(self._up if acc < 0.0 else self._lo, v)
        i_max = self.i_max
        candidates = (
            *_quadratic_roots(f * db - nb, f * dc - nc, f * dd - nd),
            0.0,
            i_max,
            *_quadratic_roots(nb * dc - nc * db, 2.0 * (nb * dd - nd * db), nc * dd - nd * dc),
        )
        best, best_err = 0.0, math.inf
        tol = 1e-9 * i_max
        for cand in candidates:
            if not (-tol <= cand <= i_max + tol):
                continue
            cand = 0.0 if cand < 0.0 else (i_max if cand > i_max else cand)
            den = db * cand * cand + dc * cand + dd
            if den == 0.0:
                continue
            err = abs((nb * cand * cand + nc * cand + nd) / den - f)
            if err < best_err:
                best, best_err = cand, err
        return best

    # ---------------------------------------------------------------- vectorised
    def _select(self, v: np.ndarray, acc: np.ndarray) -> tuple[np.ndarray, ...]:
        """(Nb, Nc, Nd, Db, Dc, Dd) arrays, loop chosen per element by the sign of acc."""
        coef = np.where((acc < 0.0)[..., None, None], self._arr[0], self._arr[1])  # (..., 3, 8)
        powers = v[..., None] ** np.arange(6)  # (..., 6)
        num = np.einsum("...ki,...i->...k", coef[..., :6], powers)  # (..., 3)
        den_b = coef[..., 0, 6] * v + coef[..., 0, 7]
        den_c = coef[..., 1, 6] * v + coef[..., 1, 7]
        den_d = v * v + coef[..., 2, 6] * v + coef[..., 2, 7]
        return num[..., 0], num[..., 1], num[..., 2], den_b, den_c, den_d

    def _clip_velocity(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(v limited to v_range, v / limited v) -- the equivalent-damper continuation."""
        if self.v_range is None:
            return v, np.ones_like(v)
        lo, hi = self.v_range
        vc = np.clip(v, lo, hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.where(vc == v, 1.0, v / vc)
        return vc, scale

    def force(self, current: Any, v: Any, acc: Any) -> Any:
        """Forward model F [N]; numpy-broadcast over current [A], v [m/s], acc [m/s2].

        Returns a float when all inputs are scalars.
        """
        i, vv, aa = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (current, v, acc)))
        vv, scale = self._clip_velocity(vv)
        nb, nc, nd, db, dc, dd = self._select(vv, aa)
        with np.errstate(divide="ignore", invalid="ignore"):
            out = scale * (nb * i * i + nc * i + nd) / (db * i * i + dc * i + dd)
        return float(out) if out.ndim == 0 else out

    def current(self, force_demand: Any, v: Any, acc: Any) -> Any:
        """Inverse model: current [A] in [0, i_max] nearest to the demanded force [N].

        numpy-broadcast over force_demand [N], v [m/s], acc [m/s2]; a float when all
        inputs are scalars. Same root choice as :meth:`current_scalar`.
        """
        f, vv, aa = np.broadcast_arrays(
            *(np.asarray(x, dtype=float) for x in (force_demand, v, acc))
        )
        finite = np.isfinite(f) & np.isfinite(vv) & np.isfinite(aa)
        f = np.where(finite, f, 0.0)
        vv = np.where(finite, vv, 0.0)
        aa = np.where(finite, aa, 0.0)
        vc, scale = self._clip_velocity(vv)
        f = f / scale
        vv = vc
        nb, nc, nd, db, dc, dd = self._select(vv, aa)
        i_max = self.i_max
        with np.errstate(all="ignore"):
            r1, r2 = _quadratic_roots_array(f * db - nb, f * dc - nc, f * dd - nd)
            e1, e2 = _quadratic_roots_array(
                nb * dc - nc * db, 2.0 * (nb * dd - nd * db), nc * dd - nd * dc
            )
            cands = np.stack(
                [r1, r2, np.zeros_like(f), np.full_like(f, i_max), e1, e2], axis=-1
            )
            tol = 1e-9 * i_max
            valid = np.isfinite(cands) & (cands >= -tol) & (cands <= i_max + tol)
            cands = np.clip(np.where(valid, cands, 0.0), 0.0, i_max)
            ci = cands
            force = (nb[..., None] * ci * ci + nc[..., None] * ci + nd[..., None]) / (
                db[..., None] * ci * ci + dc[..., None] * ci + dd[..., None]
            )
            err = np.abs(force - f[..., None])
            err = np.where(valid & np.isfinite(err), err, np.inf)
        best = np.take_along_axis(cands, np.argmin(err, axis=-1)[..., None], axis=-1)[..., 0]
        best = np.where(finite, best, 0.0)
        return float(best) if best.ndim == 0 else best

    # ---------------------------------------------------------------- files
    def to_dict(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "model": "F = sum_{i=0..5} a_i v^i / (v^2 + a6 v + a7), a_i = b_i I^2 + c_i I + d_i",
            "units": {"force": "N", "velocity": "m/s", "current": "A"},
            "loops": {"upper": "piston acceleration < 0", "lower": "piston acceleration >= 0"},
            "i_max": self.i_max,
            "velocity_range": list(self.v_range) if self.v_range is not None else None,
            "upper": self.upper.to_dict(),
            "lower": self.lower.to_dict(),
            "meta": dict(self.meta),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> MRInverseModel:
        """From the dictionary :meth:`to_dict` writes (raises ParameterError/KeyError)."""
        return cls(
            upper=LoopCoefficients(**{k: data["upper"][k] for k in "bcd"}),
            lower=LoopCoefficients(**{k: data["lower"][k] for k in "bcd"}),
            i_max=float(data.get("i_max", 3.5)),
            v_range=tuple(data["velocity_range"]) if data.get("velocity_range") else None,
            meta=dict(data.get("meta", {})),
        )

    @classmethod
    def from_file(cls, path: str | Path | None = None) -> MRInverseModel:
        """Load the coefficient file (default ``ecu/data/mr_coefficients.json``)."""
        path = DEFAULT_PATH if path is None else Path(path)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except OSError as exc:
            raise CoefficientFileError(f"{path}: cannot read: {exc.strerror or exc}") from exc
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise CoefficientFileError(f"{path}: not valid JSON: {exc}") from exc
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise CoefficientFileError(f"{path}: not an MR coefficient file (format {FORMAT})")
        try:
            return cls.from_dict(data)
        except (KeyError, TypeError, ValueError) as exc:
            raise CoefficientFileError(f"{path}: invalid coefficients: {exc}") from exc

    def to_file(self, path: str | Path | None = None) -> Path:
        """Write the coefficient file (JSON); returns its path."""
        path = DEFAULT_PATH if path is None else Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.to_dict(), indent=2) + "\n", encoding="utf-8")
        return path


def _quadratic_roots_array(
    a: np.ndarray, b: np.ndarray, c: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Both real roots of a x^2 + b x + c (NaN/inf where none), as in _quadratic_roots."""
    disc = b * b - 4.0 * a * c
    sq = np.sqrt(np.where(disc >= 0.0, disc, np.nan))
    q = -0.5 * (b + np.copysign(sq, b))
    r1 = np.where(a != 0.0, q / a, np.nan)
    r2 = np.where(q != 0.0, c / q, np.nan)
    return r1, r2


def model_from_arrays(
    upper: Sequence[Sequence[float]],
    lower: Sequence[Sequence[float]],
    i_max: float = 3.5,
    v_range: tuple[float, float] | None = None,
) -> MRInverseModel:
    """Convenience: a model from two (3, 8) arrays (rows b, c, d)."""
    return MRInverseModel(
        LoopCoefficients.from_array(np.asarray(upper)),
        LoopCoefficients.from_array(np.asarray(lower)),
        i_max,
        v_range,
    )
