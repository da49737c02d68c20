"""Ride comfort as ISO 2631-1 judges it: the W_k weighting and the metrics built on it.

- :func:`wk_filter`: the ISO 2631-1 (1997) Annex A weighting W_k for vertical acceleration,
  the cascade band-limiting high-pass (0.4 Hz) and low-pass (100 Hz), acceleration-velocity
  transition (12.5 Hz, Q 0.63) and upward step (2.37 Hz / 3.35 Hz, Q 0.91), each section
  made digital by the bilinear transform with its own corner frequency pre-warped. At a
  sampling rate fs it follows the analogue weighting to within 2 % up to fs/12.5 (80 Hz at
  1 kHz); the band limit at 100 Hz is left out when it is above 0.45 fs.
- :func:`comfort_metrics`: W_k-weighted RMS a_w [m/s2], the vibration dose value
  VDV = (integral a_w^4 dt)^(1/4) [m/s1.75], the crest factor max|a_w| / a_w, and the
  maximum transient vibration value MTVV (the largest 1 s running RMS of a_w) [m/s2].

The spectra of a run on a random road are :mod:`hil.record.spectra`. Errors are
:class:`ComfortError`.
"""

from __future__ import annotations

import math

import numpy as np

from hil.errors import HilError

__all__ = [
    "COMFORT_KEYS",
    "WK_PARAMETERS",
    "ComfortError",
    "comfort_metrics",
    "wk_filter",
    "wk_response",
    "wk_weight",
]

#: ISO 2631-1:1997 Table A.2, weighting W_k: band limits f1, f2 [Hz] (Q = 1/sqrt 2), the
#: a-v transition f3, f4 [Hz] and Q4, the upward step f5, Q5, f6, Q6 [Hz, 1].
WK_PARAMETERS: dict[str, float] = {"f1": 0.4, "f2": 100.0, "f3": 12.5, "f4": 12.5, "q4": 0.63,
                                   "f5": 2.37, "q5": 0.91, "f6": 3.35, "q6": 0.91}
_Q_BAND = 1.0 / math.sqrt(2.0)
#: Keys of :func:`comfort_metrics`, with units.
COMFORT_KEYS: dict[str, str] = {"body_acc_wk_rms": "m/s2", "body_acc_vdv": "m/s1.75",
                                "body_acc_crest": "1", "body_acc_mtvv": "m/s2"}
_MTVV_WINDOW_S = 1.0  # ISO 2631-1 6.3.1: integration time of the running RMS [s]
_LOWPASS_LIMIT = 0.45  # of fs: above it the 100 Hz band limit is left to the sampling


class ComfortError(HilError):
    """Comfort metrics or spectra asked of a record or at a rate they cannot be computed for."""


def _sections(fs: float | None) -> list[tuple[list[float], list[float]]]:
    """The W_k sections as (numerator, denominator) polynomials in s, highest power first;
    with ``fs`` the corner frequencies are pre-warped for the bilinear transform."""
    p = WK_PARAMETERS

    def omega(f: float) -> float:
        return 2.0 * math.pi * f if fs is None else 2.0 * fs * math.tan(math.pi * f / fs)

    w1, w2, w3, w4 = omega(p["f1"]), omega(p["f2"]), omega(p["f3"]), omega(p["f4"])
    w5, w6 = omega(p["f5"]), omega(p["f6"])
    out = [([1.0, 0.0, 0.0], [1.0, w1 / _Q_BAND, w1 * w1])]  # high-pass
    if fs is None or p["f2"] < _LOWPASS_LIMIT * fs:
        out.append(([w2 * w2], [1.0, w2 / _Q_BAND, w2 * w2]))  # low-pass
    out.append(([w4 * w4 / w3, w4 * w4], [1.0, w4 / p["q4"], w4 * w4]))  # a-v transition
    out.append(([1.0, w5 / p["q5"], w5 * w5], [1.0, w6 / p["q6"], w6 * w6]))  # upward step
    return out


def wk_weight(f: np.ndarray | float) -> np.ndarray:
    """|W_k| of the analogue weighting at frequencies ``f`` [Hz] (1 at the top of the step)."""
    s = 2j * math.pi * np.asarray(f, dtype=float)
    h = np.ones_like(s)
    for num, den in _sections(None):
        h = h * np.polyval(num, s) / np.polyval(den, s)
    return np.abs(h)


def wk_filter(fs: float) -> np.ndarray:
    """Second-order sections (scipy ``sos``) of W_k at sampling rate ``fs`` [Hz]."""
    if not (math.isfinite(fs) and fs > 4.0 * WK_PARAMETERS["f1"]):
        raise ComfortError(f"W_k needs a sampling rate well above 1.6 Hz, got {fs} Hz")
    from scipy.signal import bilinear  # lazy: scipy costs ~0.5 s of every hil-run's start

    rows = []
    for num, den in _sections(fs):
        b, a = bilinear(num, den, fs)
        rows.append(np.concatenate([np.pad(b, (0, 3 - len(b))), a]))
    return np.array(rows)


def wk_response(f: np.ndarray | float, fs: float) -> np.ndarray:
    """|W_k| of the digital filter at sampling rate ``fs`` [Hz], at frequencies ``f`` [Hz]."""
    from scipy.signal import sosfreqz  # lazy: scipy costs ~0.5 s of every hil-run's start

    _, h = sosfreqz(wk_filter(fs), worN=np.atleast_1d(np.asarray(f, float)), fs=fs)
    return np.abs(h)


def comfort_metrics(acc: np.ndarray, fs: float) -> dict[str, float | None]:
    """W_k RMS, VDV, crest factor and MTVV (keys :data:`COMFORT_KEYS`) of a vertical body
    acceleration ``acc`` [m/s2] sampled at ``fs`` [Hz] from rest (zero initial state)."""
    a = np.asarray(acc, dtype=float)
    if a.ndim != 1 or a.size < 2:
        raise ComfortError(f"comfort metrics need a 1-D record of at least 2 samples, got "
                           f"shape {a.shape}")
    from scipy.signal import sosfilt  # lazy: scipy costs ~0.5 s of every hil-run's start

    aw = sosfilt(wk_filter(fs), a)
    rms = float(math.sqrt(np.mean(aw * aw)))
    vdv = float((np.sum(aw ** 4) / fs) ** 0.25)
    window = max(1, min(a.size, round(_MTVV_WINDOW_S * fs)))
    energy = np.concatenate([[0.0], np.cumsum(aw * aw)])
    running = (energy[window:] - energy[:-window]) / window
    return {"body_acc_wk_rms": rms, "body_acc_vdv": vdv,
            "body_acc_crest": float(np.max(np.abs(aw)) / rms) if rms > 0 else None,
            "body_acc_mtvv": float(math.sqrt(max(0.0, float(np.max(running)))))}
