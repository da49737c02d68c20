"""Least-squares fit of the polynomial MR model (eq. 4.1) to characterization data.

Input: samples (force F [N], piston velocity v [m/s], piston acceleration acc [m/s2],
current I [A]) from sinusoidal tests at several constant currents (the paper: 0 to 3.5 A
in 0.25 A steps). Samples with acc < 0 go to the upper loop, the others to the lower.

Per loop the 24 unknowns (b_i, c_i, d_i, i = 0..7) are found in three steps, all in
normalised variables (v / max|v|, F / max|F|, I / I_max) so that the powers of v stay
well conditioned; the result is converted back to SI:

1. Linear start (Levy): F (v^2 + a6 v + a7) - sum_{i<=5} a_i v^i = 0 is linear in all
   24 unknowns, since every a_i is linear in (b_i, c_i, d_i); solved by lstsq.
2. Sanathanan-Koerner iterations: the same linear problem weighted by 1 / |D| of the
   previous estimate, which turns the equation error into (nearly) the force error.
3. Nonlinear least squares (scipy.optimize.least_squares) on the force error itself.

Fit quality is reported per current (both loops together): R^2 = 1 - SS_res / SS_tot and
NRMSE = RMSE / (max F - min F).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ecu.errors import FitError
from ecu.mr_model import LoopCoefficients, MRInverseModel

__all__ = ["CurrentFit", "FitResult", "fit_mr_model", "R2_GOAL"]

R2_GOAL = 0.97
_N = 8
_DEN_FLOOR = 1e-3  # lowest normalised denominator allowed near the data
_PENALTY = 10.0  # weight of the denominator-floor penalty residuals


@dataclass(frozen=True)
class CurrentFit:
    """Fit quality at one current level."""

    current: float  # A
    r2: float  # coefficient of determination [-]
    nrmse: float  # RMSE / (max F - min F) [-]
    rmse: float  # N
    samples: int


@dataclass(frozen=True)
class FitResult:
    """A fitted model and how well it reproduces the data."""

    model: MRInverseModel
    per_current: tuple[CurrentFit, ...]

    @property
    def r2_min(self) -> float:
        return min(q.r2 for q in self.per_current)

    @property
    def nrmse_max(self) -> float:
        return max(q.nrmse for q in self.per_current)

    def meets_goal(self, r2_goal: float = R2_GOAL) -> bool:
        return self.r2_min >= r2_goal

    def report(self) -> str:
        """A table of the fit quality per current."""
        lines = ["current [A]     R^2    NRMSE  RMSE [N]  samples"]
        for q in self.per_current:
            lines.append(
                f"{q.current:11.2f}  {q.r2:7.5f}  {q.nrmse:7.5f}  {q.rmse:8.2f}  {q.samples:7d}"
            )
        lines.append(f"min R^2 = {self.r2_min:.5f} (goal >= {R2_GOAL}), max NRMSE = "
                     f"{self.nrmse_max:.5f}")
        return "\n".join(lines)

    def quality_dict(self) -> list[dict[str, float]]:
        return [
            {"current": q.current, "r2": q.r2, "nrmse": q.nrmse, "rmse": q.rmse}
            for q in self.per_current
        ]


def _design(f: np.ndarray, u: np.ndarray, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows of the linear equation  sum a_i u^i - f a6 u - f a7 = f u^2  in x = (beta, gamma,
    delta) ordered [i*3 + k] with k = 0 (j^2), 1 (j), 2 (1)."""
    basis = np.stack([j * j, j, np.ones_like(j)], axis=-1)  # (n, 3)
    cols = []
    for i in range(_N):
        if i <= 5:
            term = u**i
        elif i == 6:
            term = -f * u
        else:
            term = -f
        cols.append(term[:, None] * basis)
    return np.concatenate(cols, axis=1), f * u * u


def _unpack(x: np.ndarray) -> np.ndarray:
    """Parameter vector -> (3, 8) array of rows (beta, gamma, delta)."""
    return x.reshape(_N, 3).T


def _basis(u: np.ndarray, j: np.ndarray) -> np.ndarray:
    """(n, 8, 3) partial derivatives of N (i <= 5) and D (i = 6, 7) by (beta, gamma, delta)_i."""
    cur = np.stack([j * j, j, np.ones_like(j)], axis=-1)  # (n, 3)
    powers = [u**i for i in range(6)] + [u, np.ones_like(u)]
    return np.stack([pw[:, None] * cur for pw in powers], axis=1)


def _eval(arr: np.ndarray, u: np.ndarray, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator of the normalised model."""
    a = arr[0][:, None] * (j * j) + arr[1][:, None] * j + arr[2][:, None]  # (8, n)
    num = sum(a[i] * u**i for i in range(6))
    den = u * u + a[6] * u + a[7]
    return num, den


def _den_grid(u_max: float) -> tuple[np.ndarray, np.ndarray]:
    """(u, j) points where the denominator must stay positive (a little beyond the data)."""
    uu, jj = np.meshgrid(np.linspace(-1.1 * u_max, 1.1 * u_max, 89), np.linspace(0.0, 1.0, 8))
    return uu.ravel(), jj.ravel()


def _fixed_denominator_start(
    f: np.ndarray, u: np.ndarray, j: np.ndarray, a7: float
) -> np.ndarray:
    """Numerator by weighted linear LS with the denominator held at u^2 + a7 (no poles)."""
    den = u * u + a7
    basis = np.stack([j * j, j, np.ones_like(j)], axis=-1)
    cols = np.concatenate([((u**i) / den)[:, None] * basis for i in range(6)], axis=1)
    scale = np.linalg.norm(cols, axis=0)
    scale[scale == 0.0] = 1.0
    x_num = np.linalg.lstsq(cols / scale, f, rcond=None)[0] / scale
    x = np.zeros(3 * _N)
    x[:18] = x_num
    x[7 * 3 + 2] = a7  # delta_7
    return x


def _scaled_lstsq(a_mat: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Least-squares solution of a_mat x = rhs with the columns scaled to unit norm."""
    col_scale = np.linalg.norm(a_mat, axis=0)
    col_scale[col_scale == 0.0] = 1.0
    return np.linalg.lstsq(a_mat / col_scale, rhs, rcond=None)[0] / col_scale


def _levy_sk_start(
    f: np.ndarray, u: np.ndarray, j: np.ndarray, sk_iterations: int
) -> np.ndarray:
    """Steps 1 and 2: Levy's linear fit, then Sanathanan-Koerner reweighting by 1 / |D|.

    f, u, j are the normalised force, velocity and current [-]; returns the parameter vector.
    """
    a_mat, rhs = _design(f, u, j)
    x = _scaled_lstsq(a_mat, rhs)
    for _ in range(sk_iterations):
        _, den = _eval(_unpack(x), u, j)
        w = 1.0 / np.maximum(np.abs(den), 1e-6 * np.max(np.abs(den)))
        x = _scaled_lstsq(a_mat * w[:, None], rhs * w)
    return x


def _min_denominator(p: np.ndarray, grid_u: np.ndarray, grid_j: np.ndarray) -> float:
    """Lowest normalised denominator [-] of parameter vector p on the (u, j) grid."""
    return float(np.min(_eval(_unpack(p), grid_u, grid_j)[1]))


def _force_error(p: np.ndarray, f: np.ndarray, u: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Normalised force error N/D - f [-] of parameter vector p (inf/nan at poles)."""
    num, den = _eval(_unpack(p), u, j)
    with np.errstate(divide="ignore", invalid="ignore"):
        return num / den - f


def _best_start(
    f: np.ndarray, u: np.ndarray, j: np.ndarray, sk_iterations: int,
    grid_u: np.ndarray, grid_j: np.ndarray,
) -> np.ndarray:
    """The pole-free start (Levy/SK or a fixed-denominator one) of least force error."""
    starts = [_levy_sk_start(f, u, j, sk_iterations)]
    starts += [_fixed_denominator_start(f, u, j, a7) for a7 in (0.003, 0.03, 0.3, 3.0)]
    valid = [p for p in starts if _min_denominator(p, grid_u, grid_j) > _DEN_FLOOR]
    if not valid:  # cannot happen: the fixed-denominator starts are pole-free
        raise FitError("no pole-free starting point for the fit")
    return min(valid, key=lambda p: float(np.sum(_force_error(p, f, u, j) ** 2)))


class _PenalisedForceError:
    """Residuals and Jacobian for step 3: the normalised force error at the data, plus a
    penalty wherever the denominator drops below ``_DEN_FLOOR`` on the (u, j) grid."""

    def __init__(
        self, f: np.ndarray, u: np.ndarray, j: np.ndarray,
        grid_u: np.ndarray, grid_j: np.ndarray,
    ) -> None:
        self.f, self.u, self.j = f, u, j
        self.grid_u, self.grid_j = grid_u, grid_j
        # (n, 8, 3): u^i (i <= 5) or u, 1 (i = 6, 7) times j^2, j, 1
        self.data_basis = _basis(u, j)
        self.grid_basis = _basis(grid_u, grid_j)

    def residual(self, p: np.ndarray) -> np.ndarray:
        """Force error [-] (non-finite values replaced by 1e6) followed by the penalties."""
        arr = _unpack(p)
        num, den = _eval(arr, self.u, self.j)
        _, gden = _eval(arr, self.grid_u, self.grid_j)
        penalty = _PENALTY * np.maximum(_DEN_FLOOR - gden, 0.0) / _DEN_FLOOR
        with np.errstate(divide="ignore", invalid="ignore"):
            res = num / den - self.f
        return np.concatenate([np.where(np.isfinite(res), res, 1e6), penalty])

    def jacobian(self, p: np.ndarray) -> np.ndarray:
        """Analytic derivative of :meth:`residual` by p (non-finite entries set to 0)."""
        arr = _unpack(p)
        num, den = _eval(arr, self.u, self.j)
        _, gden = _eval(arr, self.grid_u, self.grid_j)
        with np.errstate(divide="ignore", invalid="ignore"):
            jd = self.data_basis.copy()
            jd[:, :6, :] /= den[:, None, None]  # d(N/D)/d(numerator coefficient)
            jd[:, 6:, :] *= (-num / den**2)[:, None, None]  # d(N/D)/d(denominator coef.)
        jg = np.zeros_like(self.grid_basis)
        active = gden < _DEN_FLOOR
        jg[active, 6:, :] = -_PENALTY / _DEN_FLOOR * self.grid_basis[active, 6:, :]
        out = np.concatenate([jd.reshape(self.u.size, -1), jg.reshape(self.grid_u.size, -1)])
        return np.where(np.isfinite(out), out, 0.0)


def _fit_loop(f: np.ndarray, u: np.ndarray, j: np.ndarray, sk_iterations: int) -> np.ndarray:
    """Fit one loop in normalised variables (force f, velocity u, current j, all [-]).

    Returns the (3, 8) normalised coefficients; falls back to the best start when the
    nonlinear step ends with a denominator <= 0 on the check grid.
    """
    grid_u, grid_j = _den_grid(float(np.max(np.abs(u))))
    start = _best_start(f, u, j, sk_iterations, grid_u, grid_j)
    problem = _PenalisedForceError(f, u, j, grid_u, grid_j)
    from scipy import optimize  # lazy: scipy costs ~0.5 s of every ecu-run and hil-run start

    sol = optimize.least_squares(
        problem.residual, start, jac=problem.jacobian, method="trf", x_scale="jac",
        max_nfev=500,
    )
    return _unpack(sol.x if _min_denominator(sol.x, grid_u, grid_j) > 0.0 else start)


def _to_si(arr: np.ndarray, f_s: float, v_s: float, i_s: float) -> np.ndarray:
    """Normalised (3, 8) coefficients -> SI b, c, d."""
    scale = np.array([f_s * v_s ** (2 - i) for i in range(6)] + [v_s, v_s * v_s])
    out = arr * scale[None, :]
    out[0] /= i_s * i_s
    out[1] /= i_s
    return out


def _checked_samples(
    force: Any, v: Any, acc: Any, current: Any, i_max: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The samples as flat float arrays (F [N], v [m/s], acc [m/s2], I [A]), validated."""
    force, v, acc, current = (np.asarray(x, dtype=float).ravel() for x in (force, v, acc, current))
    if not (v.size == acc.size == current.size == force.size):
        raise FitError("force, v, acc and current must have the same length")
    good = np.isfinite(force) & np.isfinite(v) & np.isfinite(acc) & np.isfinite(current)
    if not np.all(good):
        raise FitError(f"{np.count_nonzero(~good)} samples are not finite")
    if np.any(current < 0.0) or np.any(current > i_max * (1 + 1e-9)):
        raise FitError(f"currents must lie in [0, i_max = {i_max}] A")
    return force, v, acc, current


def _thinned_loop_indices(mask: np.ndarray, current: np.ndarray, name: str,
                          max_samples: int) -> np.ndarray:
    """Indices of the loop's samples, evenly thinned to <= max_samples; checks that the
    loop has >= 3 distinct currents [A] and >= 30 samples."""
    levels = np.unique(np.round(current[mask], 9))
    if levels.size < 3 or np.count_nonzero(mask) < 30:
        raise FitError(
            f"{name} loop: need >= 3 currents and >= 30 samples, got "
            f"{levels.size} currents and {np.count_nonzero(mask)} samples"
        )
    idx = np.flatnonzero(mask)
    return idx[:: max(1, -(-idx.size // max_samples))]


def _fit_si_loops(
    force: np.ndarray, v: np.ndarray, acc: np.ndarray, current: np.ndarray, i_max: float,
    sk_iterations: int, max_samples: int,
) -> list[np.ndarray]:
    """SI (3, 8) coefficients of the upper (acc < 0) and lower loop, fitted normalised."""
    v_s = float(np.max(np.abs(v))) if force.size else 0.0  # m/s
    f_s = float(np.max(np.abs(force))) if force.size else 0.0  # N
    if v_s == 0.0 or f_s == 0.0:
        raise FitError("velocity and force must not be all zero")
    u, f, j = v / v_s, force / f_s, current / i_max
    loops = []
    for name, mask in (("upper", acc < 0.0), ("lower", acc >= 0.0)):
        idx = _thinned_loop_indices(mask, current, name, max_samples)
        arr = _fit_loop(f[idx], u[idx], j[idx], sk_iterations)
        _check_denominator(arr, name, float(np.max(np.abs(u[mask]))))
        loops.append(_to_si(arr, f_s, v_s, i_max))
    return loops


def _quality_at(level: float, meas: np.ndarray, fitted: np.ndarray) -> CurrentFit:
    """R^2, NRMSE and RMSE [N] of the fitted forces [N] against the measured ones [N]."""
    res = meas - fitted
    ss_res = float(np.sum(res**2))
    ss_tot = float(np.sum((meas - meas.mean()) ** 2))
    rmse = float(np.sqrt(np.mean(res**2)))
    span = float(np.ptp(meas))
    return CurrentFit(
        current=float(level),
        r2=1.0 - ss_res / ss_tot if ss_tot > 0.0 else float("nan"),
        nrmse=rmse / span if span > 0.0 else float("nan"),
        rmse=rmse,
        samples=int(meas.size),
    )


def _quality_per_current(
    force: np.ndarray, fitted: np.ndarray, current: np.ndarray
) -> tuple[CurrentFit, ...]:
    """Fit quality at each distinct current [A] (both loops together); forces in N."""
    quality = []
    for level in np.unique(np.round(current, 9)):
        sel = np.isclose(current, level, rtol=0.0, atol=1e-9)
        quality.append(_quality_at(level, force[sel], fitted[sel]))
    return tuple(quality)


def fit_mr_model(
    force: Any,
    v: Any,
    acc: Any,
    current: Any,
    i_max: float = 3.5,
    *,
    sk_iterations: int = 5,
    max_samples: int = 3000,
    meta: dict[str, Any] | None = None,
) -> FitResult:
    """Fit b_i, c_i, d_i of both loops to characterization samples (1-D arrays, SI units:
    force [N], v [m/s], acc [m/s2], current [A]; i_max [A]).

    Each loop is fitted on at most ``max_samples`` evenly thinned samples (the quality is
    computed on all of them). Needs at least 3 distinct currents and 30 samples in each
    loop. Raises :class:`FitError` when the data cannot support a fit or the fitted
    denominator vanishes inside the measured velocity range. The model's ``v_range`` is
    the measured velocity range.
    """
    if max_samples < 30:
        raise FitError(f"max_samples must be >= 30, got {max_samples}")
    force, v, acc, current = _checked_samples(force, v, acc, current, i_max)
    upper, lower = _fit_si_loops(force, v, acc, current, i_max, sk_iterations, max_samples)
    v_range = (float(np.min(v)), float(np.max(v)))
    model = MRInverseModel(
        LoopCoefficients.from_array(upper),
        LoopCoefficients.from_array(lower),
        i_max,
        v_range if v_range[0] < 0.0 < v_range[1] else None,
        dict(meta or {}),
    )
    result = FitResult(model, _quality_per_current(force, model.force(current, v, acc), current))
    model.meta["fit_quality"] = result.quality_dict()  # type: ignore[index]
    return result


def _check_denominator(arr: np.ndarray, name: str, u_max: float) -> None:
    """The fitted v^2 + a6 v + a7 must not vanish for |u| <= u_max, I in [0, I_max]."""
    uu = np.linspace(-u_max, u_max, 401)
    for jj in np.linspace(0.0, 1.0, 15):
        _, den = _eval(arr, uu, np.full_like(uu, jj))
        if np.any(den <= 0.0):
            raise FitError(
                f"{name} loop: the fitted denominator v^2 + a6 v + a7 changes sign inside "
                f"the measured velocity range (at I = {jj:.2f} I_max); the data do not "
                "support eq. 4.1"
            )
