"""``lateness.png``: how late each real-time tick started, over the run and as a histogram,
with the period marked and the overrun and failsafe spans shaded."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np


def _spans(flags: np.ndarray, t: np.ndarray) -> list[tuple[float, float]]:
    """(start, end) [s] of each run of True in ``flags``."""
    edges = np.flatnonzero(np.diff(np.concatenate(([0], flags.astype(np.int8), [0]))))
    return [(float(t[a]), float(t[min(b, t.size - 1)])) for a, b in zip(edges[::2], edges[1::2],
                                                                       strict=True)]


def wake_lateness_us(timing: Mapping[str, np.ndarray], period_us: float) -> np.ndarray:
    """How late each tick woke up [us], from ``timing.npz``: its lateness, plus the periods
    of the instants dropped before it (``--overrun-strategy skip`` runs a tick for a later
    instant; files without ``dropped_instants`` dropped none)."""
    dropped = timing.get("dropped_instants", 0)
    return timing["lateness_ns"] / 1e3 + dropped * period_us


def plot_lateness(plt: object, folder: Path, channels: Mapping[str, np.ndarray],
                  summary: dict) -> Path:
    """Write ``folder/lateness.png`` from ``timing.npz``; return its path."""
    data = np.load(Path(folder) / "timing.npz")
    rt = summary.get("realtime", {})
    rate = float(rt.get("rate_hz") or 1000.0)
    period_us = 1e6 / rate
    late_us = wake_lateness_us(data, period_us)
    t = np.arange(late_us.size) / rate
    fig, (ax_t, ax_h) = plt.subplots(2, 1, figsize=(9, 6.5), height_ratios=(1.4, 1))
    ax_t.plot(t, np.maximum(late_us, 1e-2), lw=0.5, color="C0", label="tick lateness")
    ax_t.axhline(period_us, color="C3", lw=1.0, ls="--", label=f"period {period_us:g} µs")
    over = late_us >= period_us
    for a, b in _spans(over, t):
        ax_t.axvspan(a, b + 1.0 / rate, color="C3", alpha=0.25, lw=0)
    failsafe = np.asarray(channels.get("failsafe", np.zeros(0)))[: t.size] > 0.5
    for a, b in _spans(failsafe, t[: failsafe.size]):
        ax_t.axvspan(a, b, color="0.5", alpha=0.3, lw=0)
    ax_t.plot([], [], color="C3", alpha=0.4, lw=6,
              label=f"overruns ({rt.get('overruns', int(over.sum()))})")
    ax_t.plot([], [], color="0.5", alpha=0.4, lw=6, label=f"failsafe ({int(failsafe.sum())} ticks)")
    ax_t.set(yscale="log", xlabel="time [s]", ylabel="lateness [µs]")
    ax_t.legend(loc="upper right", fontsize=8, ncol=2)
    ax_t.grid(alpha=0.3, which="both")
    ax_h.hist(late_us, bins=100, log=True)
    ax_h.axvline(period_us, color="C3", lw=1.0, ls="--")
    ax_h.set(xlabel="tick lateness [µs]", ylabel="ticks")
    lat = rt.get("lateness_us", {})
    floor = rt.get("floor")
    extra = (f"; machine floor {floor['overruns_per_10k']:g}/10k" if floor else "")
    fig.suptitle(f"{rate:g} Hz: p99 {lat.get('p99')} µs, max {lat.get('max')} µs, overruns "
                 f"{rt.get('overruns')} ({rt.get('overruns_per_10k')}/10k){extra}")
    fig.tight_layout()
    path = Path(folder) / "lateness.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
