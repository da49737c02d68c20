"""Ride metrics from recorded channels (the paper's Table 3 indexes and its "control flutter").

All inputs are 1-D arrays sampled at the recording times ``t`` [s]. RMS values are plain
root-mean-square values of the recorded signal (no mean removed): ``tire_load`` is the dynamic
tire load ku (zu - zr) [N] and ``susp_defl`` the suspension working space zs - zu [m], both zero
at static equilibrium. The ISO 2631-1 comfort metrics of the body acceleration (W_k RMS,
VDV, crest factor, MTVV) come from :mod:`hil.record.comfort`. Errors are :class:`MetricsError`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from hil.errors import HilError
from hil.record.comfort import COMFORT_KEYS, ComfortError, comfort_metrics

__all__ = [
    "METRIC_KEYS",
    "MetricsError",
    "flutter_count",
    "flutter_per_s",
    "peak",
    "percent_change",
    "percent_changes",
    "rms",
    "baseline_comparison",
    "metrics_span",
    "run_metrics",
    "shared_span",
    "summarize",
    "window_mask",
]

#: Keys of :func:`summarize`'s result, with units.
METRIC_KEYS: dict[str, str] = {
    "body_acc_rms": "m/s2",
    "body_acc_peak": "m/s2",
    "tire_load_rms": "N",
    "sws_rms": "m",
    "flutter_per_s": "1/s",
    **COMFORT_KEYS,
}


class MetricsError(HilError):
    """Metrics asked of empty, mismatched or non-finite data, or a zero baseline."""


def _arr(x: Any, what: str = "signal") -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 1 or a.size == 0:
        raise MetricsError(f"{what}: need a non-empty 1-D array, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        k = int(np.flatnonzero(~np.isfinite(a))[0])
        raise MetricsError(f"{what}: sample {k} is {a[k]}; the run diverged or was cut short")
    return a


def rms(x: Any) -> float:
    """Root-mean-square value of a signal (same unit as x)."""
    a = _arr(x)
    return float(math.sqrt(np.mean(a * a)))


def peak(x: Any) -> float:
    """Largest absolute value of a signal (same unit as x)."""
    return float(np.max(np.abs(_arr(x))))


def flutter_count(c_demand: Any, c_min: float, c_max: float) -> int:
    """Number of jumps of the demanded damping larger than half its range (c_max - c_min)/2
    between consecutive samples."""
    c = _arr(c_demand, "c_demand")
    if not c_max > c_min:
        raise MetricsError(f"flutter: need c_max > c_min, got c_min={c_min}, c_max={c_max}")
    return int(np.count_nonzero(np.abs(np.diff(c)) > 0.5 * (c_max - c_min)))


def flutter_per_s(c_demand: Any, t: Any, c_min: float, c_max: float) -> float:
    """The paper's "control flutter": jumps of the demanded damping [N.s/m] of more than half
    its range between consecutive samples, per second of record (t[-1] - t[0]) [1/s]."""
    tt = _arr(t, "t")
    if tt.shape != np.shape(c_demand):
        raise MetricsError(f"flutter: t has {tt.size} samples, c_demand {np.size(c_demand)}")
    span = float(tt[-1] - tt[0])
    if span <= 0.0:
        raise MetricsError("flutter: the record must span a positive time")
    return flutter_count(c_demand, c_min, c_max) / span


def percent_change(value: float, baseline: float) -> float:
    """100 (value - baseline) / |baseline| [%]; negative is a reduction."""
    if baseline == 0.0 or not math.isfinite(baseline) or not math.isfinite(value):
        raise MetricsError(f"percent change of {value} against baseline {baseline} is undefined")
    return 100.0 * (value - baseline) / abs(baseline)


def percent_changes(metrics: Mapping[str, Any], baseline: Mapping[str, Any]) -> dict[str, Any]:
    """Percent change of every numeric key present in both dicts; None where the baseline is
    zero or a value is missing/None (e.g. the flutter of a passive baseline, which is 0)."""
    out: dict[str, Any] = {}
    for key, base in baseline.items():
        val = metrics.get(key)
        if isinstance(val, (int, float)) and isinstance(base, (int, float)) and base != 0:
            out[key] = percent_change(float(val), float(base))
        else:
            out[key] = None
    return out


def window_mask(t: Any, window: tuple[float | None, float | None] | None) -> np.ndarray:
    """Boolean mask of samples with t_from <= t <= t_to (None: open end / whole record)."""
    tt = _arr(t, "t")
    mask = np.ones(tt.size, dtype=bool)
    if window is not None:
        t_from, t_to = window
        if t_from is not None:
            mask &= tt >= t_from
        if t_to is not None:
            mask &= tt <= t_to
        if np.count_nonzero(mask) < 2:
            raise MetricsError(f"window {window} s holds fewer than two samples of the record "
                               f"[{tt[0]:g}, {tt[-1]:g}] s")
    return mask


def _comfort(acc: np.ndarray, t: np.ndarray) -> dict[str, float | None]:
    """The ISO 2631-1 metrics of ``acc`` sampled at the times ``t`` [s] (None: too short)."""
    span = float(t[-1] - t[0])
    if t.size < 2 or span <= 0.0:
        return dict.fromkeys(COMFORT_KEYS)
    try:
        return comfort_metrics(acc, (t.size - 1) / span)
    except ComfortError:
        return dict.fromkeys(COMFORT_KEYS)


def summarize(
    channels: Mapping[str, Any],
    *,
    c_min: float | None = None,
    c_max: float | None = None,
    window: tuple[float | None, float | None] | None = None,
    time_key: str = "t",
) -> dict[str, float | None]:
    """The run's metrics (keys :data:`METRIC_KEYS`) from recorded channels.

    Args:
        channels: arrays by name: ``time_key`` [s], ``body_acc`` [m/s2], ``tire_load`` [N],
            ``susp_defl`` [m], optionally ``c_demand`` [N.s/m].
        c_min, c_max: damping range [N.s/m] for the flutter threshold; flutter_per_s is None
            when they or ``c_demand`` are missing.
        window: (t_from, t_to) [s] to evaluate over, None for the whole record.
        time_key: name of the time channel.
    """
    missing = [k for k in (time_key, "body_acc", "tire_load", "susp_defl") if k not in channels]
    if missing:
        raise MetricsError(f"summarize: missing channels {missing}; have {sorted(channels)}")
    t = _arr(channels[time_key], time_key)
    for k in ("body_acc", "tire_load", "susp_defl", "c_demand"):
        if k in channels and np.size(channels[k]) != t.size:
            raise MetricsError(f"summarize: {k} has {np.size(channels[k])} samples, "
                               f"{time_key} has {t.size}")
    m = window_mask(t, window)
    acc = _arr(channels["body_acc"], "body_acc")[m]
    out: dict[str, float | None] = {
        "body_acc_rms": rms(acc),
        "body_acc_peak": peak(acc),
        "tire_load_rms": rms(_arr(channels["tire_load"], "tire_load")[m]),
        "sws_rms": rms(_arr(channels["susp_defl"], "susp_defl")[m]),
        "flutter_per_s": None,
    }
    out.update(_comfort(acc, t[m]))
    if "c_demand" in channels and c_min is not None and c_max is not None:
        out["flutter_per_s"] = flutter_per_s(np.asarray(channels["c_demand"], float)[m], t[m],
                                             c_min, c_max)
    return out


def _usable(channels: Mapping[str, Any], key: str) -> bool:
    """A channel that was recorded: present, non-empty and all finite (an unbound role is
    recorded as NaN)."""
    a = channels.get(key)
    return a is not None and np.size(a) > 0 and bool(np.all(np.isfinite(a)))


def run_metrics(channels: Mapping[str, Any], c_min: float | None = None,
                c_max: float | None = None,
                window: tuple[float | None, float | None] | None = None) -> dict:
    """:func:`summarize` of a run's record, with None for each metric whose channel the
    plant does not provide (a role the mapping leaves unbound) and {} for an empty record."""
    if "t" not in channels or np.size(channels["t"]) < 2:
        return {}
    t = np.asarray(channels["t"], float)
    m = window_mask(t, window)
    out: dict[str, float | None] = dict.fromkeys(METRIC_KEYS)
    if _usable(channels, "body_acc"):
        acc = np.asarray(channels["body_acc"], float)[m]
        out["body_acc_rms"], out["body_acc_peak"] = rms(acc), peak(acc)
        out.update(_comfort(acc, t[m]))
    if _usable(channels, "tire_load"):
        out["tire_load_rms"] = rms(np.asarray(channels["tire_load"], float)[m])
    if _usable(channels, "susp_defl"):
        out["sws_rms"] = rms(np.asarray(channels["susp_defl"], float)[m])
    if _usable(channels, "c_demand") and c_min is not None and c_max is not None:
        out["flutter_per_s"] = flutter_per_s(np.asarray(channels["c_demand"], float)[m],
                                             t[m], c_min, c_max)
    return out


def metrics_span(channels: Mapping[str, Any], planned_s: float) -> dict:
    """The time span [s] the metrics cover, and whether it falls short of the plan."""
    t = np.asarray(channels.get("t", []), float)
    to_s = float(t[-1]) if t.size else 0.0
    return {"from_s": float(t[0]) if t.size else 0.0, "to_s": to_s, "planned_s": planned_s,
            "partial": bool(to_s < planned_s - 1e-9)}


def shared_span(channels: Mapping[str, Any], base: Mapping[str, Any],
                planned_s: float) -> dict:
    """The span [s] a run and its baseline both cover (the shorter record's), as
    :func:`metrics_span` gives it, with ``cut``: True when either record goes on past it."""
    t, tb = np.asarray(channels["t"], float), np.asarray(base["t"], float)
    ends = (float(t[-1]), float(tb[-1]))
    span = metrics_span(channels if ends[0] <= ends[1] else base, planned_s)
    span["cut"] = ends[0] != ends[1]
    return span


def baseline_comparison(channels: Mapping[str, Any], base: Mapping[str, Any],
                        c_range: tuple[float, float], metrics: Mapping[str, Any],
                        planned_s: float) -> dict:
    """Every column of the Table 3 row over the same span: the baseline's metrics over the
    span both records cover (``span``, :func:`shared_span`), the percent change of the run's
    against them, and, when the run went on past that span (the baseline ended early), the
    run's metrics over it as ``run_metrics``. ``metrics``: the run's over its own record.
    An empty record on either side gives no metrics and no change."""
    if not metrics or np.size(base.get("t", [])) < 2:
        return {"metrics": {}, "change_percent": {}}
    span = shared_span(channels, base, planned_s)
    window = (None, span["to_s"] + 1e-9)
    out: dict = {"span": span, "metrics": run_metrics(base, *c_range, window=window)}
    if span["cut"] and span["to_s"] < float(np.asarray(channels["t"])[-1]):
        metrics = out["run_metrics"] = run_metrics(channels, *c_range, window=window)
    out["change_percent"] = percent_changes(metrics, out["metrics"]) if out["metrics"] else {}
    return out


def cut_channels(channels: Mapping[str, Any], to_s: float) -> dict[str, np.ndarray]:
    """The rows of ``channels`` up to ``to_s`` [s] (inclusive), every channel alike."""
    keep = np.asarray(channels["t"], float) <= to_s + 1e-9
    return {name: np.asarray(values)[keep] for name, values in channels.items()}
