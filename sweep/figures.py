"""The sweep's two figures, read at once by a ride engineer.

``comfort_vs_road_holding.png``: RMS body acceleration (comfort) against RMS tire dynamic load
(road holding), both lower-is-better, one colour per controller with its own Pareto front,
and the front of all of them in black. With ``passive`` in the grid the axes are the changes
vs the passive law [%] (``<metric>_vs_passive_law_pct``), each point one design (the axes
that are not the road: controller, start values, damper, ...) averaged over the road
conditions (road, speed, seed, ...); without it, the absolute values of every run.

``change_heatmap.png``: the change of one metric vs the passive law [%] over two grid axes,
one panel per controller, averaged over the other axes; blue is better than the passive law,
red worse.

Both use the runs that went to the end of their road (verdict completed or degraded); a
stopped or failed run stays in the table, not in the figures.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from hil.record.metrics import METRIC_KEYS
from hil.record.plots import _figure_module as pyplot
from sweep.table import CHANGE_SUFFIX, PASSIVE

COMFORT, HOLDING = "body_acc_rms", "tire_load_rms"
#: The verdicts of runs whose metrics cover the whole road (a stopped run's do not).
WHOLE_RUNS = ("completed", "degraded")
LABELS = {"body_acc_rms": "RMS body acceleration", "tire_load_rms": "RMS tire dynamic load",
          "sws_rms": "RMS suspension working space", "body_acc_peak": "peak body acceleration"}


def pareto_front(points: Sequence[tuple[float, float]]) -> list[int]:
    """Indices of the points no other point dominates (both coordinates minimised; a point
    equal to another in both is kept once), sorted by the first coordinate."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    front: list[int] = []
    best_y = float("inf")
    for i in order:
        if points[i][1] < best_y:
            front.append(i)
            best_y = points[i][1]
    return front


def _whole(rows: list[dict]) -> list[dict]:
    return [r for r in rows if r.get("status") in WHOLE_RUNS]


def _finite(row: dict, *names: str) -> bool:
    return all(isinstance(row.get(n), int | float) and not isinstance(row[n], bool)
               and np.isfinite(row[n]) for n in names)


def _design_points(rows: list[dict], axes: Iterable[str], conditions: set[str],
                   x: str, y: str) -> list[tuple[str, str, float, float]]:
    """(controller, label, x, y) per design: the mean over the road conditions."""
    design_axes = [a for a in axes if a not in conditions]
    groups: dict[tuple, list[dict]] = {}
    for row in rows:
        if _finite(row, x, y):
            groups.setdefault(tuple(row.get(a) for a in design_axes), []).append(row)
    out = []
    for key, members in groups.items():
        named = dict(zip(design_axes, key, strict=True))
        controller = str(named.pop("controller", members[0].get("controller", "run")))
        label = ", ".join(f"{k}={v}" for k, v in named.items())
        out.append((controller, label, float(np.mean([m[x] for m in members])),
                    float(np.mean([m[y] for m in members]))))
    return out


def comfort_vs_road_holding(rows: list[dict], axes: Iterable[str], conditions: set[str],
                            path: Path) -> Path | None:
    """Write the comfort / road holding figure to ``path`` (runs that went to the end);
    None when no such run has both metrics."""
    rows = _whole(rows)
    relative = any(_finite(r, COMFORT + CHANGE_SUFFIX, HOLDING + CHANGE_SUFFIX) for r in rows)
    x, y = (HOLDING + CHANGE_SUFFIX, COMFORT + CHANGE_SUFFIX) if relative else (HOLDING, COMFORT)
    points = (_design_points(rows, axes, conditions, x, y) if relative else
              [(str(r.get("controller", "run")), "", float(r[x]), float(r[y]))
               for r in rows if _finite(r, x, y)])
    if not points:
        return None
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 6))
    for n, controller in enumerate(dict.fromkeys(p[0] for p in points)):
        mine = [p for p in points if p[0] == controller]
        xs, ys = [p[2] for p in mine], [p[3] for p in mine]
        colour = f"C{n % 10}"
        ax.scatter(xs, ys, color=colour, s=36, label=controller, zorder=3)
        front = pareto_front(list(zip(xs, ys, strict=True)))
        ax.plot([xs[i] for i in front], [ys[i] for i in front], color=colour, lw=1.0, alpha=0.7)
    front = pareto_front([(p[2], p[3]) for p in points])
    ax.plot([points[i][2] for i in front], [points[i][3] for i in front], "k--", lw=1.6,
            label="Pareto front (all)", zorder=2)
    if len(front) <= 12:
        for i in front:
            text = points[i][0] + (f" ({points[i][1]})" if points[i][1] else "")
            ax.annotate(text, (points[i][2], points[i][3]), fontsize=7,
                        xytext=(4, 4), textcoords="offset points")
    if relative:
        ax.axhline(0.0, color="0.6", lw=0.8)
        ax.axvline(0.0, color="0.6", lw=0.8)
        ax.set_xlabel(f"{LABELS[HOLDING]}: change vs passive law [%]  (road holding)")
        ax.set_ylabel(f"{LABELS[COMFORT]}: change vs passive law [%]  (comfort)")
        ax.set_title(f"comfort vs road holding: {len(rows)} runs, each point a design "
                     "averaged\nover the road conditions; lower left is better", fontsize=10)
    else:
        ax.set_xlabel(f"{LABELS[HOLDING]} [{METRIC_KEYS[HOLDING]}]  (road holding)")
        ax.set_ylabel(f"{LABELS[COMFORT]} [{METRIC_KEYS[COMFORT]}]  (comfort)")
        ax.set_title(f"comfort vs road holding: {len(rows)} runs; lower left is better",
                     fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _cell_means(rows: list[dict], controller: str, x_axis: str, y_axis: str,
                xs: list, ys: list, column: str) -> np.ndarray:
    grid = np.full((len(ys), len(xs)), np.nan)
    for j, yv in enumerate(ys):
        for i, xv in enumerate(xs):
            vals = [r[column] for r in rows if r.get("controller", controller) == controller
                    and r.get(x_axis) == xv and r.get(y_axis) == yv and _finite(r, column)]
            if vals:
                grid[j, i] = float(np.mean(vals))
    return grid


def change_heatmap(rows: list[dict], axis_values: dict[str, list], x_axis: str, y_axis: str,
                   metric: str, path: Path) -> Path | None:
    """Write the heatmap of ``metric``'s change vs the passive law over ``x_axis`` x
    ``y_axis`` (runs that went to the end); None when no such run has that change (no
    passive in the grid)."""
    rows = _whole(rows)
    column = metric + CHANGE_SUFFIX
    controllers = [c for c in dict.fromkeys(r.get("controller") for r in rows)
                   if c != PASSIVE and any(_finite(r, column) for r in rows
                                            if r.get("controller") == c)]
    if not controllers:
        return None
    xs, ys = axis_values[x_axis], axis_values[y_axis]
    grids = [_cell_means(rows, c, x_axis, y_axis, xs, ys, column) for c in controllers]
    lim = max(float(np.nanmax(np.abs(g))) if np.isfinite(g).any() else 0.0 for g in grids)
    lim = lim or 1.0
    plt = pyplot()
    fig, axs = plt.subplots(1, len(controllers), figsize=(1.5 + 3.6 * len(controllers), 4),
                            squeeze=False, sharey=True)
    for ax, controller, grid in zip(axs[0], controllers, grids, strict=True):
        image = ax.imshow(grid, cmap="RdBu_r", vmin=-lim, vmax=lim, origin="lower",
                          aspect="auto")
        for (j, i), value in np.ndenumerate(grid):
            if np.isfinite(value):
                ax.text(i, j, f"{value:+.1f}", ha="center", va="center", fontsize=8,
                        color="white" if abs(value) > 0.6 * lim else "black")
        ax.set_xticks(range(len(xs)), [str(v) for v in xs])
        ax.set_yticks(range(len(ys)), [str(v) for v in ys])
        ax.set_xlabel(x_axis)
        ax.set_title(controller)
    axs[0][0].set_ylabel(y_axis)
    fig.colorbar(image, ax=axs[0].tolist(), label=f"{LABELS.get(metric, metric)}: change vs "
                                                  "passive law [%]")
    fig.suptitle(f"{LABELS.get(metric, metric)} vs passive law (blue: better), mean over the "
                 "other axes")
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path
