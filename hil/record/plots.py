"""Figures of a run, sized for a report (7.2 in wide, 110 dpi):

- ``time_histories.png``: road input, body acceleration, tyre load, working space and the
  command, passive against controlled, zoomed on what happens (a bump and its settling, or
  4 s of a random road), fault, failsafe and overrun spans shaded and labelled, the
  headline metrics in the title; ``time_histories_full.png`` the whole run when it was
  zoomed;
- ``psd.png`` (random roads): the PSDs of body acceleration, tyre load and working space,
  passive against controlled, the body-resonance and wheel-hop bands marked;
- ``lateness.png`` (real time): tick lateness over the run and as a histogram
  (:mod:`hil.record.timing_plot`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from hil.baselines import LABELS, PASSIVE_DAMPER, controller_label
from hil.config import flat_config
from hil.record.run_events import SPAN_LABELS, Span, focus_window, headline, run_spans
from hil.record.spectra import MIN_SEGMENTS, run_spectra, suspension_bands
from hil.record.timing_plot import plot_lateness

WIDTH_IN, DPI = 7.2, 110
PASSIVE, CONTROLLED = "0.55", "tab:blue"
SPAN_STYLE = {"ecu_down": {"edgecolor": "0.3", "facecolor": "none", "hatch": "////"},
              "sensors_frozen": {"color": "tab:purple", "alpha": 0.15},
              "failsafe": {"color": "tab:red", "alpha": 0.22},
              "overrun": {"color": "tab:orange", "alpha": 0.9}}
BAND_STYLE = {"body": ("tab:green", "body resonance"), "wheel_hop": ("tab:purple", "wheel hop")}
PSD_RANGE_HZ = (0.3, 30.0)
#: What a PSD figure's title reports: (signal, its label, band).
PSD_HEADLINE = (("body_acc", "body acc.", "body"), ("tire_load", "tyre load", "wheel_hop"),
                ("susp_defl", "working space", "body"))


def _figure_module():
    import matplotlib  # lazy: slow to import, and only figures need it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.size": 8, "axes.titlesize": 8, "legend.fontsize": 7})
    return plt


def plot_run(folder: Path, channels: Mapping[str, np.ndarray],
             baseline: Mapping[str, np.ndarray] | None, summary: dict) -> list[Path]:
    """Write the run's figures into ``folder``; return their paths."""
    plt = _figure_module()
    folder = Path(folder)
    spans = run_spans(channels, summary, folder)
    random_road = "psd" in summary
    focus = focus_window(channels, spans, random_road, baseline)
    out = [_time_figure(plt, channels, baseline, summary, spans, focus,
                        folder / "time_histories.png")]
    if focus is not None and not random_road:
        out.append(_time_figure(plt, channels, baseline, summary, spans, None,
                                folder / "time_histories_full.png"))
    if random_road:
        out.append(_psd_figure(plt, channels, baseline, summary, folder / "psd.png"))
    if (folder / "timing.npz").exists():
        out.append(plot_lateness(plt, folder, channels, summary))
    return out


def _road_label(summary: Mapping) -> str:
    road = summary.get("road") or {}
    name = road.get("name", "?")
    if name == "bump":
        return (f"bump {road.get('height_m', 0) * 1e3:g} mm x {road.get('length_m', 0):g} m "
                f"at {road.get('speed_mps', 0):g} m/s")
    if name == "iso8608":
        return f"ISO 8608 class {road.get('road_class')} at {road.get('speed_mps', 0):g} m/s"
    return name


def _wrap(parts: Sequence[str], width: int = 95) -> list[str]:
    """``parts`` joined with commas into lines of at most about ``width`` characters."""
    lines = [""]
    for part in parts:
        if lines[-1] and len(lines[-1]) + len(part) > width:
            lines.append("")
        lines[-1] += (", " if lines[-1] else "") + part
    return [ln for ln in lines if ln]


def _title(summary: Mapping, what: str, parts: Sequence[str]) -> str:
    """The run in one line, then ``parts`` (the figure's numbers) wrapped."""
    cfg = flat_config(summary.get("config"))
    rate = cfg.get("rate_hz")
    versus = f" vs {LABELS[PASSIVE_DAMPER]}" if summary.get("baseline") else ""
    first = (f"{what}: {controller_label(cfg.get('controller', '?'))}{versus}, "
             f"{_road_label(summary)}; "
             f"{summary.get('mode', '?')}, {cfg.get('damper', '?')} damper"
             + (f", {rate:g} Hz" if rate else "") + f"; run {summary.get('status', '?')}")
    return "\n".join([first, *_wrap(parts)])


def _panels(summary: Mapping) -> list[tuple[str, str, float]]:
    """(channel, axis label, scale) of the time histories; the command the damper obeys."""
    damper = flat_config(summary.get("config")).get("damper", "mr")
    command = (("current", "coil current [A]", 1.0) if damper == "mr"
               else ("c_demand", "damping [kN s/m]", 1e-3))
    return [("zr", "road zr [mm]", 1e3), ("body_acc", "body acc. [m/s²]", 1.0),
            ("tire_load", "tyre load [N]", 1.0), ("susp_defl", "working space [mm]", 1e3),
            command]


def _shade(ax, spans: Sequence[Span]) -> None:
    """Shade every span on ``ax``; an overrun is a thin line."""
    for s in spans:
        style = SPAN_STYLE[s.kind]
        if s.kind == "overrun":
            ax.axvline(s.t1, lw=0.6, **style)
        else:
            ax.axvspan(s.t0, s.t1, lw=0, **style)


def _legend_style(style: Mapping) -> dict:
    """A span's style for its legend patch (a thin overrun line becomes a solid patch)."""
    if "hatch" in style:
        return dict(style)
    return {"facecolor": style["color"], "alpha": max(0.4, style["alpha"])}


def _span_legend(fig, spans: Sequence[Span]) -> None:
    """One legend entry per kind of span present, with how many there were."""
    from matplotlib.patches import Patch  # lazy, with matplotlib

    kinds = [k for k in SPAN_LABELS if any(s.kind == k for s in spans)]
    if not kinds:
        return
    handles = [Patch(**_legend_style(SPAN_STYLE[k]),
                     label=f"{SPAN_LABELS[k]} ({sum(s.kind == k for s in spans)} in the run)")
               for k in kinds]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), frameon=False)


def _time_figure(plt, channels: Mapping[str, np.ndarray],
                 baseline: Mapping[str, np.ndarray] | None, summary: Mapping,
                 spans: Sequence[Span], focus: tuple[tuple[float, float], str] | None,
                 path: Path) -> Path:
    panels = _panels(summary)
    fig, axes = plt.subplots(len(panels), 1, figsize=(WIDTH_IN, 8.4), sharex=True)
    controller = controller_label(flat_config(summary.get("config")).get("controller", "?"))
    t = channels["t"]
    for ax, (name, label, scale) in zip(axes, panels, strict=True):
        _shade(ax, spans)
        if baseline is not None and name in baseline and name not in ("zr", "current",
                                                                       "c_demand"):
            ax.plot(baseline["t"], np.asarray(baseline[name]) * scale, color=PASSIVE, lw=0.9,
                    label=LABELS[PASSIVE_DAMPER])
        ax.plot(t, np.asarray(channels[name]) * scale, color=CONTROLLED if name != "zr"
                else "k", lw=0.9, label=controller if name != "zr" else "road")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[1].legend(loc="upper right")
    if focus is not None:
        axes[-1].set_xlim(*focus[0])
        note = f"zoom: {focus[1]}" + ("" if "psd" in summary else
                                      "; the whole run is time_histories_full.png")
        axes[-1].set_xlabel(f"time [s]   ({note})")
    else:
        axes[-1].set_xlim(float(t[0]) - float(t[1] - t[0]), float(t[-1]))
        axes[-1].set_xlabel("time [s]   (whole run)")
    fig.suptitle(_title(summary, "Time histories", headline(summary)), fontsize=8)
    _span_legend(fig, spans)
    fig.tight_layout(rect=(0, 0.03 if spans else 0, 1, 1))
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _psd_figure(plt, channels: Mapping[str, np.ndarray],
                baseline: Mapping[str, np.ndarray] | None, summary: Mapping,
                path: Path) -> Path:
    run = run_spectra(channels)
    base = run_spectra(baseline) if baseline is not None else {}
    bands = (summary.get("psd") or {}).get("bands") or suspension_bands({})
    rows = [("body_acc", "body acc. [(m/s²)²/Hz]", 1.0), ("tire_load", "tyre load [N²/Hz]", 1.0),
            ("susp_defl", "working space [mm²/Hz]", 1e6)]
    fig, axes = plt.subplots(len(rows), 1, figsize=(WIDTH_IN, 7.6), sharex=True)
    controller = controller_label(flat_config(summary.get("config")).get("controller", "?"))
    for ax, (name, label, scale) in zip(axes, rows, strict=True):
        for band, b in bands.items():
            color, text = BAND_STYLE.get(band, ("0.5", band))
            ax.axvspan(b["from_hz"], b["to_hz"], color=color, alpha=0.12, lw=0)
            if ax is axes[0]:
                ax.text(b["f_hz"], 1.02, text, transform=ax.get_xaxis_transform(),
                        ha="center", va="bottom", color=color)
        for spectra, color, text in ((base, PASSIVE, LABELS[PASSIVE_DAMPER]),
                                     (run, CONTROLLED, controller)):
            if name in spectra:
                f = spectra["f"]
                keep = (f >= PSD_RANGE_HZ[0]) & (f <= PSD_RANGE_HZ[1])
                ax.loglog(f[keep], spectra[name][keep] * scale, color=color, lw=1.0,
                          label=text)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3, which="major")
        ax.grid(alpha=0.15, which="minor", axis="x")
    axes[0].legend(loc="lower left")
    axes[-1].set_xlim(*PSD_RANGE_HZ)
    ticks = [0.3, 0.5, 1, 2, 3, 5, 10, 20, 30]
    axes[-1].set_xticks(ticks, [f"{x:g}" for x in ticks])
    method = (summary.get("psd") or {}).get("method", "Welch")
    axes[-1].set_xlabel(f"frequency [Hz]   ({method})")
    segments = (summary.get("psd") or {}).get("segments")
    if segments is not None and segments < MIN_SEGMENTS:
        axes[0].text(0.99, 0.96, f"warning: {segments} Welch segment(s) averaged (fewer than "
                     f"{MIN_SEGMENTS}): each line scatters by about "
                     f"{100 / math.sqrt(segments):.0f} %", transform=axes[0].transAxes,
                     ha="right", va="top", color="C3", fontsize=7,
                     bbox={"facecolor": "white", "edgecolor": "C3", "alpha": 0.9})
    fig.suptitle(_title(summary, "PSDs", _psd_headline(summary)), fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _psd_headline(summary: Mapping) -> list[str]:
    """The band RMS changes against the passive damper, from the summary's ``psd`` part."""
    band_rms = (summary.get("psd") or {}).get("band_rms") or {}
    parts = []
    for name, label, band in PSD_HEADLINE:
        change = ((band_rms.get(name) or {}).get(band) or {}).get("change_percent")
        if change is not None:
            parts.append(f"{label} in the {band.replace('_', '-')} band {change:+.1f} %")
    return [f"band RMS vs {LABELS[PASSIVE_DAMPER]}: " + parts[0], *parts[1:]] if parts else []
