"""What happened in a run, in time, for its figures: the spans of faults, failsafe and
overruns, the stretch worth looking at, and the headline numbers.

Pure data (no matplotlib): :func:`run_spans` reads the recorded channels, the summary's
fault events and ``timing.npz``; :func:`focus_window` chooses the x-range of the time
histories; :func:`headline` is the line of metrics a figure's title carries.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: Kinds of span, in drawing order, with their legend labels.
SPAN_LABELS: dict[str, str] = {
    "ecu_down": "ECU process down",
    "sensors_frozen": "sensor values frozen",
    "failsafe": "bench failsafe (no valid command)",
    "overrun": "tick overrun",
}
_ACTIVITY = 0.05  # of the peak: what counts as something happening
_MARGIN_S = 0.3  # [s] shown before and after it
_EXCERPT_S = 4.0  # [s] of a random road around its largest body acceleration
_ZOOM_SHARE = 0.8  # a window longer than this share of the run is no zoom


@dataclass(frozen=True)
class Span:
    """A stretch of simulated time [s] and what it was (a key of :data:`SPAN_LABELS`)."""

    t0: float
    t1: float
    kind: str


def _runs_of(flag: np.ndarray, t: np.ndarray, h: float, kind: str) -> list[Span]:
    """Spans where ``flag`` is true, each tick covering [t - h, t]."""
    if not flag.any():
        return []
    edges = np.diff(np.concatenate([[0], flag.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return [Span(float(t[a] - h), float(t[b]), kind) for a, b in zip(starts, ends, strict=True)]


def _fault_spans(summary: Mapping, t_end: float) -> list[Span]:
    """ECU down (kill to restart or end) and frozen sensors, from the summary's events."""
    out: list[Span] = []
    events = (summary.get("faults") or {}).get("events") or []
    killed = None
    for e in sorted(events, key=lambda e: e["t"]):
        if e["fault"] == "ECU process killed":
            killed = e["t"]
        elif e["fault"] == "ECU process restarted" and killed is not None:
            out.append(Span(killed, e["t"], "ecu_down"))
            killed = None
        elif e["fault"] == "sensors frozen":
            length = e.get("for_s")
            out.append(Span(e["t"], t_end if length is None else e["t"] + length,
                            "sensors_frozen"))
    if killed is not None:
        out.append(Span(killed, t_end, "ecu_down"))
    return out


def overrun_times(folder: Path, rate_hz: float) -> np.ndarray:
    """Simulated times [s] of the ticks that started a period or more late (``timing.npz``)."""
    path = Path(folder) / "timing.npz"
    if not path.exists() or not rate_hz:
        return np.zeros(0)
    late = np.load(path)["lateness_ns"]
    period_ns = 1e9 / rate_hz
    return (np.flatnonzero(late >= period_ns) + 1) / rate_hz


def run_spans(channels: Mapping[str, np.ndarray], summary: Mapping,
              folder: Path) -> list[Span]:
    """Every fault, failsafe and overrun span of a run, in :data:`SPAN_LABELS` order."""
    t = np.asarray(channels["t"], float)
    if t.size < 2:
        return []
    h = float(t[1] - t[0])
    spans = _fault_spans(summary, float(t[-1]))
    failsafe = np.asarray(channels.get("failsafe", np.zeros(t.size)), float)
    spans += _runs_of(failsafe > 0.5, t, h, "failsafe")
    rate = (summary.get("realtime") or {}).get("rate_hz") or 0.0
    spans += [Span(x - h, x, "overrun") for x in overrun_times(folder, rate)]
    order = list(SPAN_LABELS)
    return sorted(spans, key=lambda s: (order.index(s.kind), s.t0))


def _active_range(t: np.ndarray, signals: Sequence[np.ndarray]) -> tuple[float, float] | None:
    """First and last time any of ``signals`` exceeds its share of its own peak."""
    lo, hi = None, None
    for x in signals:
        x = np.abs(np.nan_to_num(np.asarray(x, float)))
        if x.size != t.size or not x.max() > 0:
            continue
        idx = np.flatnonzero(x > _ACTIVITY * x.max())
        lo = t[idx[0]] if lo is None else min(lo, t[idx[0]])
        hi = t[idx[-1]] if hi is None else max(hi, t[idx[-1]])
    return None if lo is None else (float(lo), float(hi))


def focus_window(channels: Mapping[str, np.ndarray], spans: Sequence[Span],
                 random_road: bool, baseline: Mapping[str, np.ndarray] | None = None
                 ) -> tuple[tuple[float, float], str] | None:
    """The x-range of the time histories and what it shows; None: the whole run is it.

    A road event (a bump) is shown from the road's first rise to the settling of the body
    and the tyre, of the run and of its passive baseline; a random road as the 4 s around
    its largest body acceleration; fault and failsafe spans are always inside."""
    t = np.asarray(channels["t"], float)
    if t.size < 2:
        return None
    if random_road:
        k = int(np.argmax(np.abs(np.nan_to_num(channels["body_acc"]))))
        lo = max(float(t[0]), float(t[k]) - _EXCERPT_S / 2)
        hi = min(float(t[-1]), lo + _EXCERPT_S)
        what = f"{hi - lo:.0f} s around the largest body acc. of {t[-1] - t[0]:.0f} s"
    else:
        road = _active_range(t, [channels["zr"]])
        moving = [channels["body_acc"], channels.get("tire_load", [])]
        if baseline is not None and np.size(baseline.get("t", [])) == t.size:
            moving += [baseline["body_acc"], baseline.get("tire_load", [])]
        motion = _active_range(t, moving)
        if road is None or motion is None:
            return None
        lo, hi, what = min(road[0], motion[0]), max(road[1], motion[1]), "road event and settling"
    for s in spans:
        if s.kind != "overrun":
            lo, hi = min(lo, s.t0), max(hi, s.t1)
    lo, hi = max(float(t[0]), lo - _MARGIN_S), min(float(t[-1]), hi + _MARGIN_S)
    if hi - lo > _ZOOM_SHARE * (t[-1] - t[0]):
        return None
    return (lo, hi), what


def _change(summary: Mapping, key: str) -> str:
    c = ((summary.get("baseline") or {}).get("change_percent") or {}).get(key)
    return "" if c is None else f" ({c:+.1f} %)"


def headline(summary: Mapping) -> list[str]:
    """The run's headline metrics, with the change against the passive damper where there is
    one."""
    m = summary.get("metrics") or {}
    parts = []
    for key, label, unit, fmt in (("body_acc_rms", "body acc. RMS", "m/s²", "{:.3f}"),
                                  ("body_acc_wk_rms", "W_k", "m/s²", "{:.3f}"),
                                  ("body_acc_vdv", "VDV", "m/s¹·⁷⁵", "{:.2f}"),
                                  ("tire_load_rms", "tyre load RMS", "N", "{:.0f}"),
                                  ("sws_rms", "working space RMS", "mm", "{:.1f}")):
        value = m.get(key)
        if value is None:
            continue
        value = value * 1e3 if unit == "mm" else value
        parts.append(f"{label} {fmt.format(value)} {unit}{_change(summary, key)}")
    return parts
