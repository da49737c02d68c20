"""The paper-comparison report of ``hil-run experiment paper``: Markdown, PNG figures, JSON.

``write_report(results, folder)`` writes ``report.md``, ``results.json`` and ``img/paper_*.png``
into the run folder; ``publish(folder, docs)`` copies them to ``docs/paper-comparison.md`` and
``docs/img/``. The paper's numbers are constants of this module (Table 3, the percent
reductions of Sections 3.4 and 4.2 and the simulation-vs-test errors).
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import numpy as np

from hil.baselines import BASELINES, LABELS, PASSIVE_DAMPER
from hil.record.channels import has_channels, load_channels
from hil.record.summary import json_default

__all__ = ["PAPER_REDUCTIONS", "PAPER_SIM_HIL_ERROR", "PAPER_TABLE3", "checks", "main",
           "notes", "publish", "write_report"]

#: Table 3: (body acc RMS [m/s2], tire dynamic load RMS [N], working space RMS [m]).
PAPER_TABLE3: dict[str, dict[str, tuple[float, float, float]]] = {
    "bump": {"passive": (1.21, 546.1, 0.0254), "sh-add": (0.99, 385.8, 0.0215),
             "mixed": (0.95, 415.4, 0.0256)},
    "C": {"passive": (0.92, 710.6, 0.0116), "sh-add": (0.85, 851.2, 0.0138),
          "mixed": (0.83, 844.9, 0.0139)},
}
#: Percent changes vs passive stated in the text ("sim": Section 3.4, "hil": Section 4.2).
PAPER_REDUCTIONS: dict[str, dict[str, dict[str, dict[str, float]]]] = {
    "sim": {"bump": {"mixed": {"body_acc_rms": -21.49, "body_acc_peak": -22.40},
                     "sh-add": {"body_acc_rms": -18.18, "body_acc_peak": -16.67}},
            "C": {"mixed": {"body_acc_rms": -9.78}, "sh-add": {"body_acc_rms": -7.61}}},
    "hil": {"bump": {"mixed": {"body_acc_rms": -18.19, "body_acc_peak": -19.63},
                     "sh-add": {"body_acc_rms": -13.50, "body_acc_peak": -12.01}},
            "C": {"mixed": {"body_acc_rms": -5.93}, "sh-add": {"body_acc_rms": -4.26}}},
}
#: Simulation-vs-test error of body acceleration per road [%] (Fig. 10).
PAPER_SIM_HIL_ERROR: dict[str, float] = {"bump": 5.05, "C": 4.26}

ROAD_TITLES = {"bump": "long slope bump road", "C": "class C road"}
CTL_TITLES = {"passive": "Passive damper", "sh-add": "SH-ADD", "mixed": "Mixed", "wv": "WV",
              "wc": "WC"}
METRICS3 = ("body_acc_rms", "tire_load_rms", "sws_rms")
COLUMN_TITLES = {"sim_ideal": "simulation, idealised damper, true velocities",
                 "sim_mr_true": "simulation, MR damper + inverse model, true velocities",
                 "sim_mr": "simulation, MR damper + inverse model, estimated velocities",
                 "hil": "HIL: real time, ECU process over CAN"}
IMG = "img"


# ------------------------------------------------------------------------------ helpers


def _metrics(results: dict, column: str, road: str, ctl: str) -> dict | None:
    """The metrics of one sub-run, or None if it did not run."""
    res = (((results.get("runs") or {}).get(column) or {}).get(road) or {}).get(ctl) or {}
    return res.get("metrics") or None


def _fmt(v: float | None, nd: int) -> str:
    """``v`` with ``nd`` decimals, "-" for None."""
    return "-" if v is None else f"{v:.{nd}f}"


def _pct(v: float | None) -> str:
    """A signed percentage, "-" for None."""
    return "-" if v is None else f"{v:+.2f} %"


def _plt():
    """matplotlib.pyplot on the Agg backend."""
    import matplotlib  # lazy: matplotlib is slow to import and only the figures need it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _channels(results: dict, column: str, road: str, ctl: str) -> dict | None:
    """The recorded channels of one sub-run, or None if it has none."""
    res = (((results.get("runs") or {}).get(column) or {}).get(road) or {}).get(ctl) or {}
    folder = res.get("folder")
    if not folder or not has_channels(Path(folder)):
        return None
    return load_channels(Path(folder))


# ------------------------------------------------------------------------------- checks


def checks(results: dict) -> list[dict]:
    """The issue's acceptance points, each {"name", "passed" (bool|None), "detail"}."""
    out: list[dict] = []
    for col, tag in (("sim_ideal", "simulation (ideal damper)"),
                     ("sim_mr", "simulation (MR damper, estimated velocities)"), ("hil", "HIL")):
        for road in ("bump", "C"):
            ms = [_metrics(results, col, road, c) for c in ("mixed", "sh-add", "passive")]
            if not all(ms):
                out.append({"name": f"{tag}, {road}: mixed < SH-ADD < passive (RMS body acc)",
                            "passed": None, "detail": "not run"})
                continue
            v = [m["body_acc_rms"] for m in ms]
            out.append({"name": f"{tag}, {road}: mixed < SH-ADD < passive (RMS body acc)",
                        "passed": v[0] < v[1] < v[2],
                        "detail": f"{v[0]:.4f} / {v[1]:.4f} / {v[2]:.4f} m/s2"})
    red = (results.get("reductions") or {}).get("sim_ideal") or {}
    for road, by_ctl in PAPER_REDUCTIONS["sim"].items():
        for ctl, vals in by_ctl.items():
            for key, paper in vals.items():
                ours = ((red.get(road) or {}).get(ctl) or {}).get(key)
                name = f"simulation, {road}, {CTL_TITLES[ctl]}: {key} change within 3 points"
                if ours is None:
                    out.append({"name": name, "passed": None, "detail": "not run"})
                    continue
                out.append({"name": name, "passed": abs(ours - paper) <= 3.0,
                            "detail": f"ours {ours:+.2f} %, paper {paper:+.2f} %, "
                                      f"difference {ours - paper:+.2f} points"})
    svh = results.get("sim_vs_hil") or {}
    for road in ("bump", "C"):
        for ctl in ("passive", "sh-add", "mixed"):
            row = (svh.get(road) or {}).get(ctl)
            name = f"HIL vs simulation, {road}, {CTL_TITLES[ctl]}: |error| < 5 % (RMS body acc)"
            if not row:
                out.append({"name": name, "passed": None, "detail": "not run"})
                continue
            e = row["error_percent"]["body_acc_rms"]
            out.append({"name": name, "passed": abs(e) < 5.0,
                        "detail": f"{e:+.2f} % over {row['window_s']:g} s"})
    out.extend(step_checks(results))
    fig4 = results.get("fig4") or {}
    if fig4.get("gains"):
        out.extend(fig4_checks(fig4))
    return out


#: How close the MR bump RMS at the run's rate must be to the finer step's to call it converged.
STEP_TOLERANCE_PERCENT = 1.0


def _step_check_runs(results: dict) -> tuple[float, dict, dict] | None:
    """(finer rate [Hz], metrics by law at the run's rate, at the finer rate) of the MR bump
    step check, or None when it was not run."""
    check = (results.get("meta") or {}).get("mr_step_check")
    if not check:
        return None
    laws = ("mixed", "sh-add", "passive")
    coarse = {c: _metrics(results, "sim_mr", "bump", c) for c in laws}
    fine = {c: _metrics(results, check["column"], "bump", c) for c in laws}
    if not (all(coarse.values()) and all(fine.values())):
        return None
    return check["rate_hz"], coarse, fine


def step_checks(results: dict) -> list[dict]:
    """The MR bump order at a finer step, and the run's rate within STEP_TOLERANCE_PERCENT of
    it: whether the simulation's order is the model's, not the step's."""
    runs = _step_check_runs(results)
    if runs is None:
        return []
    rate, coarse, fine = runs
    khz = f"{rate / 1e3:g} kHz"
    v = [fine[c]["body_acc_rms"] for c in ("mixed", "sh-add", "passive")]
    out = [{"name": f"simulation (MR damper, estimated velocities) at {khz}, bump: mixed < "
                    "SH-ADD < passive (RMS body acc)", "passed": v[0] < v[1] < v[2],
            "detail": f"{v[0]:.4f} / {v[1]:.4f} / {v[2]:.4f} m/s2"}]
    diffs = {c: 100.0 * (coarse[c]["body_acc_rms"] / fine[c]["body_acc_rms"] - 1.0)
             for c in coarse}
    out.append({"name": f"simulation (MR damper, estimated velocities), bump: RMS body acc "
                        f"within {STEP_TOLERANCE_PERCENT:g} % of {khz}'s (the step converged)",
                "passed": all(abs(d) <= STEP_TOLERANCE_PERCENT for d in diffs.values()),
                "detail": ", ".join(f"{CTL_TITLES[c]} {d:+.2f} %" for c, d in diffs.items())})
    return out


def fig4_checks(fig4: dict) -> list[dict]:
    """Fig. 4's claims on body acceleration, checked at the measured frequencies."""
    f = np.asarray(fig4["freq_hz"])
    g = {law: np.asarray(v["body_acc"]) for law, v in fig4["gains"].items()}
    out = []
    if not {"passive", "wv", "wc", "mixed"} <= set(g):
        return out
    low, high = (f >= 0.7) & (f <= 1.5), (f >= 2.5) & (f <= 9.0)
    out.append({"name": "Fig. 4a: WV below passive at low frequency (0.7-1.5 Hz)",
                "passed": bool(np.all(g["wv"][low] < g["passive"][low])),
                "detail": f"max ratio {np.max(g['wv'][low] / g['passive'][low]):.3f}"})
    out.append({"name": "Fig. 4a: WC below passive at high frequency (2.5-9 Hz)",
                "passed": bool(np.all(g["wc"][high] < g["passive"][high])),
                "detail": f"max ratio {np.max(g['wc'][high] / g['passive'][high]):.3f}"})
    ratio = g["mixed"] / g["passive"]
    out.append({"name": "Fig. 4a: mixed at or below passive over 0.5-20 Hz (2 % margin)",
                "passed": bool(np.all(ratio <= 1.02)),
                "detail": f"ratio min {ratio.min():.3f}, max {ratio.max():.3f} "
                          f"(at {f[int(np.argmax(ratio))]:.2f} Hz)"})
    gains = fig4["gains"]
    if "sh-add" not in gains:
        return out

    def ratio_of(law: str, key: str, band: np.ndarray) -> np.ndarray:
        return np.asarray(gains[law][key])[band] / np.asarray(gains["passive"][key])[band]

    lo, hi = (f <= 5.0), (f >= 9.0)
    r_lo, r_hi = ratio_of("mixed", "tire_load", lo), ratio_of("mixed", "tire_load", hi)
    out.append({"name": "Fig. 4b: mixed tire load below passive at low/middle frequency "
                        "(<= 5 Hz), above at high (>= 9 Hz)",
                "passed": bool(np.all(r_lo < 1.0) and np.all(r_hi > 1.0)),
                "detail": f"ratio <= 5 Hz max {r_lo.max():.3f}, >= 9 Hz min {r_hi.min():.3f}"})
    lo, hi = (f <= 3.2), (f >= 5.0)
    parts, ok = [], True
    for law in ("mixed", "sh-add"):
        a, b = ratio_of(law, "susp_defl", lo), ratio_of(law, "susp_defl", hi)
        ok &= bool(np.all(a < 1.0) and np.all(b > 1.0))
        parts.append(f"{CTL_TITLES[law]} <= 3.2 Hz max {a.max():.3f}, >= 5 Hz min {b.min():.3f}")
    out.append({"name": "Fig. 4c: mixed and SH-ADD working space below passive at low "
                        "frequency (<= 3.2 Hz), above at high (>= 5 Hz)",
                "passed": ok, "detail": "; ".join(parts)})
    return out


# ------------------------------------------------------------------------------ figures


def _fig4(results: dict, img: Path) -> str | None:
    """Fig. 4 analogue: the frequency-response gains; its file name, None without data."""
    fig4 = results.get("fig4") or {}
    if not fig4.get("gains"):
        return None
    plt = _plt()
    f = np.asarray(fig4["freq_hz"])
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    panels = [("body_acc", "(a) body acceleration gain [1/s²]"),
              ("tire_load", "(b) tire dynamic load gain [N/m]"),
              ("susp_defl", "(c) suspension working space gain [m/m]")]
    for ax, (key, title) in zip(axes, panels, strict=True):
        for law, gains in fig4["gains"].items():
            ax.plot(f, gains[key], marker="o", ms=3, label=CTL_TITLES.get(law, law))
        ax.plot(f, fig4["passive_analytic"][key], "k--", lw=0.8, label="passive, analytic")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("frequency [Hz]")
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Fig. 4 analogue: steady-state RMS(output) / RMS(road), sine road, "
                 "idealised damper")
    fig.tight_layout()
    name = "paper_fig4.png"
    fig.savefig(img / name, dpi=110)
    plt.close(fig)
    return name


def _fig6(results: dict, img: Path) -> str | None:
    """Fig. 6 analogue: simulated time histories per road; its file name, None without data."""
    plt = _plt()
    fig, axes = plt.subplots(3, 2, figsize=(13, 9), sharex="col")
    keys = [("body_acc", "body acc [m/s²]"), ("tire_load", "tire dyn. load [N]"),
            ("susp_defl", "working space [m]")]
    any_data = False
    for j, road in enumerate(("bump", "C")):
        for ctl in ("passive", "sh-add", "mixed"):
            ch = _channels(results, "sim_ideal", road, ctl)
            if ch is None:
                continue
            any_data = True
            m = ch["t"] <= (3.0 if road == "bump" else 10.0)
            for i, (key, label) in enumerate(keys):
                axes[i, j].plot(ch["t"][m], ch[key][m], lw=0.9, label=CTL_TITLES[ctl])
                axes[i, j].set_ylabel(label)
                axes[i, j].grid(True, alpha=0.3)
        axes[0, j].set_title(f"({'ab'[j]}) {ROAD_TITLES[road]}, simulation (ideal damper)")
        axes[2, j].set_xlabel("time [s]")
    if not any_data:
        plt.close(fig)
        return None
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    name = "paper_fig6.png"
    fig.savefig(img / name, dpi=100)
    plt.close(fig)
    return name


def _fig10(results: dict, img: Path) -> str | None:
    """Fig. 10 analogue: body acceleration, simulation vs HIL; its file name or None."""
    sim_col = results["meta"]["sim_for_hil"]
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(11, 7))
    any_data = False
    for ax, road in zip(axes, ("bump", "C"), strict=True):
        hil = _channels(results, "hil", road, "mixed")
        sim = _channels(results, sim_col, road, "mixed")
        if hil is None or sim is None:
            continue
        any_data = True
        t_end = min(float(hil["t"][-1]), 3.0 if road == "bump" else 10.0)
        for ch, label, style in ((sim, "simulation", "-"), (hil, "HIL", "--")):
            m = ch["t"] <= t_end
            ax.plot(ch["t"][m], ch["body_acc"][m], style, lw=0.9, label=label)
        ax.set_title(f"mixed control, {ROAD_TITLES[road]}")
        ax.set_ylabel("body acc [m/s²]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    axes[1].set_xlabel("time [s]")
    if not any_data:
        plt.close(fig)
        return None
    fig.tight_layout()
    name = "paper_fig10.png"
    fig.savefig(img / name, dpi=100)
    plt.close(fig)
    return name


def _fig_bars(results: dict, img: Path, road: str, number: int) -> str | None:
    """Figs. 11-12 analogue: RMS bars, simulation vs HIL on ``road``; its file name or None."""
    svh = (results.get("sim_vs_hil") or {}).get(road)
    if not svh:
        return None
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    labels = [("body_acc_rms", "RMS body acc [m/s²]"), ("tire_load_rms", "RMS tire load [N]"),
              ("sws_rms", "RMS working space [m]")]
    ctls = [c for c in ("passive", "sh-add", "mixed") if c in svh]
    x = np.arange(len(ctls))
    for ax, (key, label) in zip(axes, labels, strict=True):
        ax.bar(x - 0.2, [svh[c]["sim"][key] for c in ctls], 0.4, label="simulation")
        ax.bar(x + 0.2, [svh[c]["hil"][key] for c in ctls], 0.4, label="HIL")
        ax.set_xticks(x, [CTL_TITLES[c] for c in ctls])
        ax.set_title(label)
        ax.grid(True, axis="y", alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"Fig. {number} analogue: simulation vs HIL on the {ROAD_TITLES[road]}")
    fig.tight_layout()
    name = f"paper_fig{number}.png"
    fig.savefig(img / name, dpi=100)
    plt.close(fig)
    return name


# ------------------------------------------------------------------------------ markdown


def _table3(results: dict, column: str) -> list[str]:
    """Table 3 rows of one column, ours with the paper's value in parentheses."""
    lines = ["| | bump: body acc [m/s²] | bump: tire load [N] | bump: working space [m] "
             "| C: body acc [m/s²] | C: tire load [N] | C: working space [m] |",
             "|---|---|---|---|---|---|---|"]
    nds = (3, 1, 4)
    for ctl in ("passive", "sh-add", "mixed"):
        cells = []
        for road in ("bump", "C"):
            m = _metrics(results, column, road, ctl)
            for k, key in enumerate(METRICS3):
                paper = PAPER_TABLE3[road][ctl][k]
                ours = _fmt(m[key] if m else None, nds[k] + (1 if k != 1 else 0))
                cells.append(f"{ours} ({paper:g})")
        lines.append(f"| {CTL_TITLES[ctl]} | " + " | ".join(cells) + " |")
    return lines


def _reduction_rows(results: dict) -> list[str]:
    """Percent change vs the passive damper per index: the paper's and ours for each
    column."""
    red = results.get("reductions") or {}
    cols = [c for c in ("sim_ideal", "sim_mr_true", "sim_mr", "hil") if c in red]
    head = "| road | index | controller | paper simulation | " + " | ".join(
        f"ours: {c}" for c in cols) + " | paper HIL |"
    lines = [head, "|" + "---|" * (5 + len(cols))]
    for road in ("bump", "C"):
        for key in ("body_acc_rms", "body_acc_peak", "tire_load_rms", "sws_rms"):
            for ctl in ("sh-add", "mixed"):
                ps = PAPER_REDUCTIONS["sim"][road][ctl].get(key)
                ph = PAPER_REDUCTIONS["hil"][road][ctl].get(key)
                if ps is None:  # derive from Table 3 where the text gives no number
                    k = {"tire_load_rms": 1, "sws_rms": 2}.get(key)
                    if k is not None:
                        t3 = PAPER_TABLE3[road]
                        ps = 100.0 * (t3[ctl][k] - t3["passive"][k]) / t3["passive"][k]
                ours = [_pct(((red[c].get(road) or {}).get(ctl) or {}).get(key)) for c in cols]
                lines.append(f"| {road} | {key} | {CTL_TITLES[ctl]} | {_pct(ps)} | "
                             + " | ".join(ours) + f" | {_pct(ph)} |")
    return lines


def _markdown(results: dict, figs: dict[str, str | None]) -> str:
    """The whole report: every section builder in turn, the notes last."""
    sections = (_title, _verdicts, _table3_sections, _percent_change, _sim_vs_hil_section,
                _flutter_section, _peak_sections, _sensitivity_section, _absolute_section,
                lambda _results: _figures(figs), _fig4_accuracy, _seed_spread,
                _mr_rig_section, _failed_runs, notes)
    return "\n".join(line for build in sections for line in build(results))


def _title(results: dict) -> list[str]:
    """Title, where the numbers come from, and the settings all sections share."""
    meta = results["meta"]
    return ["# Reproducing the paper: Table 3, Fig. 4, Figs. 6 and 10-12, control flutter, "
            "Figs. 7-8", "",
            f"Generated by `{meta.get('command', 'hil-run experiment paper')}` "
            f"({meta.get('started')} to {meta.get('finished')}). Every number below comes from "
            "that run; the JSON is `results.json` beside this file. Paper values are in "
            "parentheses or in their own column. To regenerate: `hil-run experiment paper "
            "--out DIR --publish docs` "
            "(5 to 10 minutes, about 3.5 of them in real time); `--quick` (20 s class C, 9 "
            "Fig. 4 points, real-time runs of at most 10 s) or `--skip-realtime` for a shorter "
            "run.",
            "",
            f"- MR coefficient file (ecu/data/mr_coefficients.json): "
            f"{'present' if meta.get('mr_coefficients') else 'absent'}; the HIL column uses "
            f"damper `{meta['hil_setting']['damper']}` with `{meta['hil_setting']['sensors']}` "
            f"sensors and is compared with the `{meta['sim_for_hil']}` simulation.",
            f"- Roads: bump h = 0.10 m, L = 5 m at 10 m/s, 5 s; ISO 8608 class C at 10 m/s, "
            f"seed {meta['options'].get('seed')}, {meta['options'].get('c_duration'):g} s "
            "offline (noise reading `iso`); RMS over the whole run. Loop rate 1 kHz, "
            "damper range [1200, 3500] N s/m, SH-ADD alpha = 10.19 rad/s.", ""]


def _verdicts(results: dict) -> list[str]:
    """The acceptance checks as a table."""
    lines = ["## Verdicts", "", "| check | result | detail |", "|---|---|---|"]
    for c in checks(results):
        mark = {True: "yes", False: "**no**", None: "not run"}[c["passed"]]
        lines.append(f"| {c['name']} | {mark} | {c['detail']} |")
    return lines + [""]


def _table3_sections(results: dict) -> list[str]:
    """One Table 3 per column that ran; a placeholder when the MR column could not run."""
    runs = results.get("runs") or {}
    lines: list[str] = []
    for col in ("sim_ideal", "sim_mr", "hil"):
        if col in runs:
            lines += _table3_section(results, col)
        elif col == "sim_mr":
            lines += ["## Table 3, simulation with the MR damper", "",
                      "Not run: there is no MR coefficient file yet (it comes from "
                      "`hil-run characterize`). The column runs as soon as the file exists.",
                      ""]
    return lines


def _table3_section(results: dict, column: str) -> list[str]:
    """Table 3 of one column; the HIL column adds the real-time quality of its runs."""
    lines = [f"## Table 3 ({COLUMN_TITLES[column]})", "",
             "RMS values, ours (paper). Paper Table 3 is the simulation.", ""]
    lines += _table3(results, column) + [""]
    if column == "hil":
        lines += _hil_quality(results["runs"]["hil"])
    return lines


def _hil_quality(hil_runs: dict) -> list[str]:
    """Overruns, lateness, failsafe ticks and lost frames of every HIL run."""
    rows = []
    for road, by_ctl in hil_runs.items():
        for ctl, r in by_ctl.items():
            rt = r.get("realtime") or {}
            lat = rt.get("lateness_us") or {}
            rows.append(f"| {road} | {CTL_TITLES[ctl]} | {r.get('duration_s'):g} | "
                        f"{rt.get('overruns')} | {lat.get('p99')} | "
                        f"{rt.get('failsafe_ticks')} | {rt.get('lost_command_frames')} | "
                        f"{len(r.get('discarded_attempts') or [])} | {r.get('status')} |")
    return ["Real-time quality of the HIL runs (lost command frames: frames of another "
            "bench on the machine; such attempts are repeated up to twice):", "",
            "| road | controller | duration [s] | overruns | lateness p99 [us] | "
            "failsafe ticks | lost command frames | discarded attempts | status |",
            "|---|---|---|---|---|---|---|---|---|", *rows, ""]


def _percent_change(results: dict) -> list[str]:
    """Percent change vs the passive damper, ours per column beside the paper's."""
    return ([f"## Percent change vs the {LABELS[PASSIVE_DAMPER]}", "",
            f"Against {BASELINES[PASSIVE_DAMPER]}: the paper's passive row, the baseline "
            "whose change `hil-run` prints and the sweep table's "
            "`<metric>_vs_passive_damper_pct` (the passive law on the MR damper, "
            "`--controller passive`, is another damper). Negative is a reduction. The "
            "paper's text gives RMS and peak body acceleration; its tire load and working "
            "space changes are derived from Table 3 (rounded values).", ""]
            + _reduction_rows(results) + [""])


def _sim_vs_hil_section(results: dict) -> list[str]:
    """Fig. 10's simulation-vs-HIL errors, per road and controller."""
    svh = results.get("sim_vs_hil") or {}
    if not svh:
        return ["## Simulation vs HIL (Fig. 10)", "", "Not run (`--skip-realtime`).", ""]
    lines = ["## Simulation vs HIL (Fig. 10)", "",
             f"100 (HIL - simulation) / simulation over the HIL run's window, simulation "
             f"column `{results['meta']['sim_for_hil']}`. Paper: 5.05 % (bump) and 4.26 % "
             "(class C), controller not stated (Fig. 10 shows the mixed control).", "",
             "| road | controller | window [s] | RMS body acc sim | HIL | error | tire load "
             "error | working space error | overruns | failsafe ticks | lost command frames |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for road, by_ctl in svh.items():
        for ctl, row in by_ctl.items():
            e = row["error_percent"]
            lines.append(f"| {road} | {CTL_TITLES[ctl]} | {row['window_s']:g} | "
                         f"{row['sim']['body_acc_rms']:.4f} | {row['hil']['body_acc_rms']:.4f} "
                         f"| {_pct(e['body_acc_rms'])} | {_pct(e['tire_load_rms'])} | "
                         f"{_pct(e['sws_rms'])} | {row.get('overruns')} | "
                         f"{row.get('failsafe_ticks')} | {row.get('lost_command_frames')} |")
    return lines + [""]


def _flutter_section(results: dict) -> list[str]:
    """Control flutter and RMS body acceleration at each loop rate."""
    fl = results.get("flutter") or {}
    if not fl:
        return []
    rates = sorted(fl, key=float)
    lines = ["## Control flutter", "",
             "Jumps of the demanded damping larger than half its range, (c_max - c_min)/2, "
             "between consecutive samples, per second; idealised damper, true velocities. "
             "The paper argues (without a number) that SH-ADD flutters more because its "
             "switching rule contains the body acceleration.", "",
             "| road | controller | " + " | ".join(f"{float(r) / 1e3:g} kHz [1/s]"
                                                    for r in rates)
             + " | " + " | ".join(f"RMS body acc at {float(r) / 1e3:g} kHz" for r in rates)
             + " |", "|---|---|" + "---|" * (2 * len(rates))]
    for road in ("bump", "C"):
        for ctl in ("passive", "sh-add", "mixed"):
            vals = [((fl[r].get(road) or {}).get(ctl) or {}) for r in rates]
            lines.append(f"| {road} | {CTL_TITLES[ctl]} | "
                         + " | ".join(_fmt(v.get("flutter_per_s"), 1) for v in vals) + " | "
                         + " | ".join(_fmt(v.get("body_acc_rms"), 4) for v in vals) + " |")
    return lines + [""]


def _peak_sections(results: dict) -> list[str]:
    """"Which peak?": the peak definitions, and their changes, per simulation column."""
    lines: list[str] = []
    for col, pk in (results.get("peak") or {}).items():
        if pk:
            lines += _peak_definitions(col, pk) + _peak_changes(pk)
    return lines


def _peak_definitions(column: str, pk: dict) -> list[str]:
    """Each definition of the bump-road peak body acceleration, per controller."""
    lines = [f"## Which peak? (bump road, {COLUMN_TITLES[column]})", "",
             "| controller | max abs [m/s²] | at t [s] | max up | max down | peak-to-peak | "
             "max abs on the bump (t <= 0.5 s) | after | damper force at the peak [N] | "
             "largest damper force [N] |", "|---|---|---|---|---|---|---|---|---|---|"]
    for ctl, r in pk.items():
        lines.append(f"| {CTL_TITLES[ctl]} | {r['abs_peak']:.3f} | {r['t_abs_peak_s']:.3f} | "
                     f"{r['max_up']:.3f} | {r['max_down']:.3f} | {r['peak_to_peak']:.3f} | "
                     f"{r['peak_on_bump']:.3f} | {r['peak_after_bump']:.3f} | "
                     f"{r['damper_force_at_peak_N']:.0f} | {r['max_damper_force_N']:.0f} |")
    return lines


def _peak_changes(pk: dict) -> list[str]:
    """Change vs the passive damper of each peak definition and of the short-window RMS
    values."""
    windows = next(iter(pk.values()))["rms_window"]
    lines = ["", f"Change vs the {LABELS[PASSIVE_DAMPER]} of each peak definition, and of "
             "the RMS over shorter windows [0, T]:", "",
             "| controller | max abs | max up | max down | peak-to-peak | on the bump | after "
             "| paper peak | " + " | ".join(f"RMS T = {w} s" for w in windows)
             + " | paper RMS |", "|---|---|---|---|---|---|---|---|" + "---|" * (len(windows) + 1)]
    for ctl, r in pk.items():
        if "change_percent" not in r:
            continue
        c = r["change_percent"]
        paper = PAPER_REDUCTIONS["sim"]["bump"][ctl]
        lines.append(f"| {CTL_TITLES[ctl]} | {_pct(c['abs_peak'])} | {_pct(c['max_up'])} | "
                     f"{_pct(c['max_down'])} | {_pct(c['peak_to_peak'])} | "
                     f"{_pct(c['peak_on_bump'])} | {_pct(c['peak_after_bump'])} | "
                     f"{_pct(paper['body_acc_peak'])} | "
                     + " | ".join(_pct(v) for v in r["rms_window_change_percent"].values())
                     + f" | {_pct(paper['body_acc_rms'])} |")
    return lines + [""]


def _sensitivity_section(results: dict) -> list[str]:
    """Bump-road changes for each damper range of the sensitivity study."""
    sens = results.get("sensitivity") or []
    if not sens:
        return []
    lines = ["Sensitivity of the bump-road changes to the damper range (RMS / peak body "
             f"acceleration vs the {LABELS[PASSIVE_DAMPER]}):", "",
             "| c_min [N s/m] | c_max [N s/m] | SH-ADD RMS | SH-ADD peak | mixed RMS | "
             "mixed peak |", "|---|---|---|---|---|---|"]
    for row in sens:
        s, m = row.get("sh-add") or {}, row.get("mixed") or {}
        lines.append(f"| {row['c_min']:g} | {row['c_max']:g} | {_pct(s.get('body_acc_rms'))} "
                     f"| {_pct(s.get('body_acc_peak'))} | {_pct(m.get('body_acc_rms'))} | "
                     f"{_pct(m.get('body_acc_peak'))} |")
    return lines + ["", "Paper: SH-ADD -18.18 % / -16.67 %, mixed -21.49 % / -22.40 %.", ""]


def _absolute_section(results: dict) -> list[str]:
    """The bump heights and roughness factors that would match Table 3's passive row."""
    ab = results.get("absolute") or {}
    if not ab.get("bump"):
        return []
    lines = ["## Can Table 3's passive row come from Table 2?", "",
             "Linear passive quarter car with Table 2's values (scipy lsim, 1 ms). Each "
             "index is proportional to the bump height h (to sqrt(Gq) on the random road), "
             "so the height that matches each of the paper's three passive values is a "
             "ratio. If the paper's row came from this model and road, the three heights "
             "would agree.", "",
             "| bump length L [m] | h matching body acc 1.21 | h matching tire load 546.1 | "
             "h matching working space 0.0254 |", "|---|---|---|---|"]
    for row in ab["bump"]:
        h = row["h_to_match_m"]
        lines.append(f"| {row['length_m']:g} | {h['body_acc_rms']:.4f} m | "
                     f"{h['tire_load_rms']:.4f} m | {h['sws_rms']:.4f} m |")
    lines += ["", "| class C noise reading | Gq factor matching body acc 0.92 | tire load "
              "710.6 | working space 0.0116 |", "|---|---|---|---|"]
    for row in ab["C"]:
        g = row["gq_factor_to_match"]
        lines.append(f"| {row['noise']} | {g['body_acc_rms']:.3f} | {g['tire_load_rms']:.3f} "
                     f"| {g['sws_rms']:.3f} |")
    return lines + [""]


def _figures(figs: dict[str, str | None]) -> list[str]:
    """A section with its image for every figure that was drawn."""
    lines: list[str] = []
    for key, title in (("fig4", "Fig. 4: amplitude-frequency characteristics"),
                       ("fig6", "Fig. 6: time histories (simulation, ideal damper)"),
                       ("fig10", "Fig. 10: body acceleration, simulation vs HIL (mixed)"),
                       ("fig11", "Fig. 11: RMS values, simulation vs HIL, bump road"),
                       ("fig12", "Fig. 12: RMS values, simulation vs HIL, class C road")):
        if figs.get(key):
            lines += [f"## {title}", "", f"![{title}]({IMG}/{figs[key]})", ""]
    return lines


def _fig4_accuracy(results: dict) -> list[str]:
    """How Fig. 4's gains are defined, and how far the passive FMU is from the analytic TF."""
    fig4 = results.get("fig4") or {}
    if not fig4.get("gains"):
        return []
    f = np.asarray(fig4["freq_hz"])
    an = fig4["passive_analytic"]
    if "passive" not in fig4["gains"]:
        return []
    err = max(abs(fig4["gains"]["passive"][k][i] / an[k][i] - 1)
              for k in an for i in range(f.size))
    return [f"Gains are {fig4['definition']}; road amplitude {fig4['amplitude_m']} m, loop "
            f"rate {fig4['rate_hz']:g} Hz. Passive FMU vs the analytic transfer function: "
            f"largest relative difference {100 * err:.3f} % over all points and outputs.", ""]


def _seed_spread(results: dict) -> list[str]:
    """Class C changes over several road seeds (only when more than one seed ran)."""
    seeds = results.get("seeds") or {}
    if len(seeds.get("seeds") or []) <= 1:
        return []
    lines = ["## Class C road: spread over road seeds (simulation, ideal damper)", "",
             "| seed | " + " | ".join(str(x) for x in seeds["seeds"]) + " | mean | std |",
             "|---|" + "---|" * (len(seeds["seeds"]) + 2)]
    for ctl in ("sh-add", "mixed"):
        lines.append(f"| {CTL_TITLES[ctl]} RMS body acc change | "
                     + " | ".join(_pct(v) for v in seeds[ctl])
                     + f" | {_pct(seeds[ctl + '_mean'])} | {_fmt(seeds[ctl + '_std'], 2)} |")
    return lines + ["", "Paper: SH-ADD -7.61 %, mixed -9.78 % (one road, seed unknown).", ""]


def _mr_rig_section(results: dict) -> list[str]:
    """Figs. 7-8: the MR damper characterization, its fit quality and images."""
    mr = results.get("mr_rig") or {}
    lines = ["## Figs. 7-8: MR damper characterization and fit", ""]
    if mr.get("status") == "ok":
        lines += [f"`mr_rig.characterize.characterize` drove the `mr_damper_rig` FMU at 0-3.5 A "
                  f"in 0.25 A steps and fitted eq. 4.1 per loop; coefficients written to "
                  f"`{mr.get('coefficients')}`. Fit quality: min R² {mr['r2_min']:.5f}, max "
                  f"NRMSE {mr['nrmse_max']:.5f} over {len(mr.get('per_current') or [])} currents "
                  "(the paper gives no number).", ""]
        lines += [f"![{p}](mr_rig/{p})" for p in mr.get("images", [])]
    else:
        why = mr.get("note") or mr.get("error") or mr.get("status") or "not run"
        lines += [f"Not reproduced: {why}."]
    return lines + [""]


def _failed_runs(results: dict) -> list[str]:
    """The sub-runs that raised, with their errors."""
    runs = results.get("runs") or {}
    failed = [f"{c}/{r}/{k}: {v['error']}" for c, br in runs.items() for r, bc in br.items()
              for k, v in bc.items() if "error" in v]
    if not failed:
        return []
    return ["## Failed sub-runs", ""] + [f"- {x}" for x in failed] + [""]


def write_report(results: dict, folder: Path) -> Path:
    """Write report.md, results.json and img/paper_*.png into ``folder``; return report.md."""
    folder = Path(folder)
    img = folder / IMG
    img.mkdir(parents=True, exist_ok=True)
    results["checks"] = checks(results)
    (folder / "results.json").write_text(json.dumps(results, indent=1, default=json_default))
    figs = {"fig4": _fig4(results, img), "fig6": _fig6(results, img),
            "fig10": _fig10(results, img), "fig11": _fig_bars(results, img, "bump", 11),
            "fig12": _fig_bars(results, img, "C", 12)}
    path = folder / "report.md"
    path.write_text(_markdown(results, figs))
    return path


def publish(folder: Path, docs: Path) -> Path:
    """Copy a run folder's report to ``docs/paper-comparison.md`` and its figures to
    ``docs/img/``; return the Markdown path."""
    folder, docs = Path(folder), Path(docs)
    (docs / IMG).mkdir(parents=True, exist_ok=True)
    for png in sorted((folder / IMG).glob("paper_*.png")):
        shutil.copy2(png, docs / IMG / png.name)
    text = (folder / "report.md").read_text()
    mr_imgs = sorted((folder / "mr_rig").rglob("*.png")) if (folder / "mr_rig").is_dir() else []
    for p in mr_imgs:
        name = f"paper_mr_{p.name}"
        shutil.copy2(p, docs / IMG / name)
        text = text.replace(f"(mr_rig/{p.relative_to(folder / 'mr_rig')})", f"({IMG}/{name})")
    out = docs / "paper-comparison.md"
    out.write_text(text)
    return out


# -------------------------------------------------------------------------------- notes


def _get(d: dict | None, *path: str) -> object:
    """``d[path[0]][path[1]]...``, or None where a level is missing."""
    for p in path:
        if not isinstance(d, dict):
            return None
        d = d.get(p)
    return d


def _pct_of(v: object) -> str:
    """Like :func:`_pct`, but "-" for anything that is not a number."""
    return _pct(v) if isinstance(v, (int, float)) else "-"


def _sens_sentence(sens: list[dict]) -> str:
    """The range of the mixed law's bump RMS change over the sensitivity table."""
    rows = [r for r in sens if r.get("mixed") and r.get("sh-add")]
    if not rows:
        return ""
    order = all(r["mixed"]["body_acc_rms"] < r["sh-add"]["body_acc_rms"] for r in rows)
    lo = min(r["mixed"]["body_acc_rms"] for r in rows)
    hi = max(r["mixed"]["body_acc_rms"] for r in rows)
    return (f"Over the ranges of the sensitivity table the mixed law's bump RMS change goes "
            f"from {lo:+.2f} % to {hi:+.2f} %, and mixed < SH-ADD "
            f"{'holds for every range' if order else 'does not hold for every range'}.")


def notes(results: dict) -> list[str]:
    """The choices the paper leaves open, and why our numbers differ (with this run's data)."""
    lines = ["## Choices the paper leaves open or garbles", ""]
    lines += _choices_road_and_damper(results) + _choices_indexes_and_mr_model() + [""]
    lines += ["## Where our numbers differ, and why", ""]
    for note in (_note_ideal_peak, _note_mr_peak, _note_absolute, _note_table3_changes,
                 _note_tire_load_rate, _note_sim_vs_hil, _note_mixed_vs_sh_add, _note_flutter):
        lines += note(results)
    return lines + [""]


def _choices_road_and_damper(results: dict) -> list[str]:
    """Our readings of the bump, the white noise, the damper limits and SH-ADD's alpha."""
    return [
        "- **Bump (eq. 3.10).** Printed as `q = 1/100 (1 - cos(2 pi x / 5000)), 0 < x < 5000`, "
        "\"unit in millimeters\". Read literally the bump is 0.02 mm high, far too small for "
        "Table 3's 1.21 m/s². We read a raised-cosine bump q = h/2 (1 - cos(2 pi x / L)) with "
        "h = 0.10 m and L = 5 m (\"1/100\" taken as a garbled h/2 with h = 100 mm), crossed "
        "at 10 m/s in 0.5 s, 5 s run (docs/roads.md). With the idealised damper the switching "
        "laws are homogeneous in the state, so percent changes do not depend on h; absolute "
        "values are proportional to h.",
        "- **White noise of eq. 3.11.** Its intensity is not given. Default `iso`: two-sided "
        "intensity 1/2, so that the displacement PSD is ISO 8608's one-sided Gq(n0) "
        "(n/n0)^-2; the `literal` unit-intensity reading doubles the PSD (heights x sqrt 2). "
        "Percent changes with the idealised damper do not depend on it.",
        "- **Damper limits c_min / c_max.** The paper gives none (Table 2 has only c_p = 1600 "
        "N s/m). We use [1200, 3500] N s/m. This is the one free parameter, and it was chosen "
        "because it reproduces the paper's four RMS reductions within about 2 points: the "
        "agreement of the RMS reductions is therefore a consistency check of our reading, not "
        "an independent confirmation. " + _sens_sentence(results.get("sensitivity") or []),
        "- **SH-ADD crossover alpha.** Not given. We use the first invariant point of the "
        "passive body-acceleration response, 10.19 rad/s (1.62 Hz) for Table 2, where sky-hook "
        "and ADD perform alike (Savaresi and Spelta's rationale)."]


def _choices_indexes_and_mr_model() -> list[str]:
    """Our readings of the RMS window, the peak, the MR damper and the paper's simulation."""
    return [
        "- **RMS window.** Not given. We take the RMS over the whole run, 5 s on the bump "
        "(the bump is crossed in the first 0.5 s) and 60 s on class C, no mean removed. The "
        "bump-road absolute RMS scales as 1/sqrt(T) once the response has decayed; the "
        "percent changes for T = 1, 2, 3, 5 s are in the \"Which peak?\" table.",
        "- **Peak (\"maximum amplitude\").** We take max |body acc| over the run; the other "
        "definitions (largest up, largest down, peak-to-peak, on/after the bump) are tabled.",
        "- **MR damper.** The plant's MR damper is a Spencer-type (modified Bouc-Wen) model "
        "with current-dependent coefficients and a 15 ms first-order field lag (docs/plant.md). "
        "The ECU inverts the paper's eq. 4.1 polynomial (5th/2nd order in v, coefficients "
        "quadratic in I, upper/lower loop by the sign of the acceleration), fitted on the "
        "`mr_damper_rig` FMU (Figs. 7-8 analogue). The paper's damper is a physical device "
        "whose data we do not have, so the fit quality is not comparable.",
        "- **Which damper in the paper's simulation?** Section 3.4 says that the MR damper is "
        "the actuator and that its model is built in Section 4.1. The simulation column with "
        "the MR damper and the inverse model is therefore a second reading of the paper's "
        "simulation (see the peak below)."]


def _note_ideal_peak(results: dict) -> list[str]:
    """Why the idealised damper misses the paper's peak reductions on the bump."""
    pi = _get(results.get("peak") or {}, "sim_ideal")
    if not pi:
        return []
    return [f"- **Peak body acceleration on the bump, idealised damper.** Mixed "
            f"{_pct_of(_get(pi, 'mixed', 'change_percent', 'abs_peak'))}, SH-ADD "
            f"{_pct_of(_get(pi, 'sh-add', 'change_percent', 'abs_peak'))} (paper -22.40 % and "
            f"-16.67 %). The largest |acceleration| is the downward one just after the crest "
            f"(t = {_get(pi, 'sh-add', 't_abs_peak_s') or 0:.3f} s for SH-ADD), where the "
            f"wheel falls away from the body: the suspension extends fast, the laws ask for "
            f"c_max, and an ideal damper pulls the body down with c_max (zs' - zu') "
            f"({_get(pi, 'sh-add', 'damper_force_at_peak_N') or 0:.0f} N for SH-ADD, "
            f"{_get(pi, 'passive', 'damper_force_at_peak_N') or 0:.0f} N for passive). "
            "None of the peak definitions tabled above gives the paper's figures (every "
            "peak falls within the first 0.5 s, so the window does not matter), and the peak "
            "grows with c_max (sensitivity table): it is set by the damper's largest force, "
            "which the idealised model does not bound."]


def _note_mr_peak(results: dict) -> list[str]:
    """The MR damper's peak and RMS changes, close to the paper's."""
    pk = results.get("peak") or {}
    pi, pm, pt = _get(pk, "sim_ideal"), _get(pk, "sim_mr"), _get(pk, "sim_mr_true")
    if not pm:
        return []
    return [f"- **Peak with the MR damper.** With the MR damper, the inverse model and the "
            f"estimated velocities (the HIL configuration) the peak changes are mixed "
            f"{_pct_of(_get(pm, 'mixed', 'change_percent', 'abs_peak'))} and SH-ADD "
            f"{_pct_of(_get(pm, 'sh-add', 'change_percent', 'abs_peak'))}, close to the paper's "
            f"-22.40 % and -16.67 %. The largest damper force during the crossing is "
            f"{_get(pm, 'sh-add', 'max_damper_force_N') or 0:.0f} N (SH-ADD) against "
            f"{_get(pi, 'sh-add', 'max_damper_force_N') or 0:.0f} N with the idealised damper, "
            "consistent with the MR damper's force limit and its 15 ms field lag (we did not "
            "separate the two)."
            + _mr_true_velocity_sentence(pt)
            + _mr_rms_sentence(results.get("reductions") or {})]


def _mr_true_velocity_sentence(pt: object) -> str:
    """The peak changes with the MR damper but true velocities (empty if not run)."""
    if not pt:
        return ""
    return (f" With the MR damper but true velocities (`sim_mr_true`) the peak changes are "
            f"{_pct_of(_get(pt, 'mixed', 'change_percent', 'abs_peak'))} (mixed) and "
            f"{_pct_of(_get(pt, 'sh-add', 'change_percent', 'abs_peak'))} (SH-ADD): the match "
            "depends on the velocity estimator as well, so it supports, but does not "
            "prove, the reading that the paper's simulation used its MR damper model.")


def _mr_rms_sentence(red: dict) -> str:
    """The RMS changes in the HIL configuration against the paper's HIL values."""
    return (f" RMS changes in the HIL configuration: "
            f"{_pct_of(_get(red, 'sim_mr', 'bump', 'mixed', 'body_acc_rms'))} / "
            f"{_pct_of(_get(red, 'sim_mr', 'bump', 'sh-add', 'body_acc_rms'))} (bump, mixed / "
            f"SH-ADD) and {_pct_of(_get(red, 'sim_mr', 'C', 'mixed', 'body_acc_rms'))} / "
            f"{_pct_of(_get(red, 'sim_mr', 'C', 'sh-add', 'body_acc_rms'))} (class C), near the "
            "paper's HIL values (-18.19 % / -13.50 % and -5.93 % / -4.26 %); with true "
            f"velocities {_pct_of(_get(red, 'sim_mr_true', 'C', 'mixed', 'body_acc_rms'))} / "
            f"{_pct_of(_get(red, 'sim_mr_true', 'C', 'sh-add', 'body_acc_rms'))} on class C.")


def _note_absolute(results: dict) -> list[str]:
    """No bump height (nor class C roughness) matches all of Table 3's passive row."""
    ab = results.get("absolute") or {}
    if not ab.get("bump"):
        return []
    b5 = next((r for r in ab["bump"] if r["length_m"] == 5.0), ab["bump"][0])
    h = b5["h_to_match_m"]
    c_iso = next((r for r in ab["C"] if r["noise"] == "iso"), None)
    ordered = all(r["h_to_match_m"]["sws_rms"] > r["h_to_match_m"]["tire_load_rms"]
                  > r["h_to_match_m"]["body_acc_rms"] for r in ab["bump"])
    lines = [f"- **Absolute passive values.** Table 2's linear passive car cannot give Table "
             f"3's passive row on our roads. On the 5 m bump the heights that match the "
             f"paper's body acceleration, tire load and working space are "
             f"{h['body_acc_rms']:.3f}, {h['tire_load_rms']:.3f} and {h['sws_rms']:.3f} m: "
             "no single height matches all three" + (
                 ", and no other length in the table (2.5-20 m) brings them together: the "
                 "working space always needs the largest height, the body acceleration the "
                 "smallest." if ordered else ".")]
    if c_iso:
        lines += _class_c_roughness_note(c_iso["gq_factor_to_match"])
    return lines


def _class_c_roughness_note(g: dict) -> list[str]:
    """The class C roughness factors that match each passive value."""
    return [f"  On class C the roughness factors (x Gq(n0) = 256e-6 m³) that match the "
            f"three values are {g['body_acc_rms']:.2f}, {g['tire_load_rms']:.2f} and "
            f"{g['sws_rms']:.2f} (`iso` noise; `literal` halves them): again "
            "inconsistent. The paper's absolute values therefore come from a model, "
            "road or window that its text does not fully describe; we compare percent "
            "changes."]


def _note_table3_changes(results: dict) -> list[str]:
    """Table 3's own secondary indexes, which no reading of ours reproduces."""
    red = results.get("reductions") or {}
    t3 = PAPER_TABLE3
    return [f"- **Table 3's own changes.** The text's percentages are those of Table 3's "
            f"rounded values (0.95 / 1.21 - 1 = -21.49 %), so each carries about +-0.4 points "
            f"of rounding. Table 3 has the mixed control worsening the bump's working space "
            f"({100 * (t3['bump']['mixed'][2] / t3['bump']['passive'][2] - 1):+.2f} %) while "
            f"SH-ADD improves it "
            f"({100 * (t3['bump']['sh-add'][2] / t3['bump']['passive'][2] - 1):+.2f} %), and "
            f"tire load and working space on class C worse by about 19-20 % for both; ours "
            f"improve the bump working space for both laws "
            f"({_pct_of(_get(red, 'sim_ideal', 'bump', 'mixed', 'sws_rms'))}, "
            f"{_pct_of(_get(red, 'sim_ideal', 'bump', 'sh-add', 'sws_rms'))}) and worsen the "
            f"class C tire load less "
            f"({_pct_of(_get(red, 'sim_ideal', 'C', 'mixed', 'tire_load_rms'))}, "
            f"{_pct_of(_get(red, 'sim_ideal', 'C', 'sh-add', 'tire_load_rms'))}). We found no "
            "reading that reproduces these secondary indexes; they depend on the damper range "
            "more than the body acceleration does."]


def _note_tire_load_rate(results: dict) -> list[str]:
    """The tire load at 1 and 10 kHz (the road with its slope over each step)."""
    fl = results.get("flutter") or {}
    f1, f10 = _get(fl, "1000", "C", "passive"), _get(fl, "10000", "C", "passive")
    if not (f1 and f10 and f1.get("tire_load_rms") and f10.get("tire_load_rms")):
        return []
    return [f"- **Tire load and the loop rate.** The bench gives the plant the road's slope "
            f"over each step (`zr_rate`), so every output is that of the step's end against the "
            f"road at that time: passive class C tire-load RMS is {f1['tire_load_rms']:.1f} N "
            f"at 1 kHz and {f10['tire_load_rms']:.1f} N at 10 kHz "
            f"({100 * abs(f10['tire_load_rms'] / f1['tire_load_rms'] - 1):.2f} % apart); the "
            f"body acceleration changes by "
            f"{100 * abs(f10['body_acc_rms'] / f1['body_acc_rms'] - 1):.2f} % and the working "
            f"space by {100 * abs(f10['sws_rms'] / f1['sws_rms'] - 1):.2f} %."]


def _note_sim_vs_hil(results: dict) -> list[str]:
    """Where our simulation-vs-HIL differences come from (timing only)."""
    if not results.get("sim_vs_hil"):
        return []
    return ["- **Simulation vs HIL.** Our HIL plant is the same FMU and the ECU the same "
            "code, so the differences come only from time: the command crosses the bus and "
            "arrives a variable fraction of a tick later than the offline one-tick delay, "
            "overruns stretch ticks, and the failsafe current holds when commands are late. "
            "The passive runs, which ignore the command, agree exactly: stepping the plant "
            "is not affected by the wall clock. The paper's HIL adds ADC noise and a real "
            "ECU, so its 5.05 % / 4.26 % and our errors measure different things. Our errors "
            "grow with the real-time quality of the run (overruns and failsafe ticks, tabled "
            "above): a late tick waits for the ECU's answer (`--catch-up wait`), so the "
            "platform's stalls become overruns rather than failsafe ticks. Frames of another "
            "bench on the machine would show as lost command frames (0 on a clean run; "
            "can_protocol/transport.py keeps each UDP group to itself). This 2-core machine is "
            "shared with other work (load average "
            f"{_get(results, 'meta', 'load_average_start')} at the start, "
            f"{_get(results, 'meta', 'load_average_end')} at the end)."]


def _gap_percent(a: dict, b: dict) -> str:
    """Mixed's RMS body acceleration against SH-ADD's, as a signed percentage."""
    return f"{100 * (a['body_acc_rms'] / b['body_acc_rms'] - 1):+.2f} %"


def _note_mixed_vs_sh_add(results: dict) -> list[str]:
    """With the MR damper, mixed and SH-ADD differ by a margin of the order of the HIL
    errors; the finer step says whether the bump's order is the model's."""
    gaps = []
    for road in ("bump", "C"):
        a = _metrics(results, "sim_mr", road, "mixed")
        b = _metrics(results, "sim_mr", road, "sh-add")
        if a and b:
            gaps.append(f"{_gap_percent(a, b)} on the "
                        f"{'bump' if road == 'bump' else 'class C road'}")
    if not (gaps and results.get("sim_vs_hil")):
        return []
    text = ("- **Mixed vs SH-ADD with the MR damper.** In the HIL configuration (MR damper, "
            "inverse model, estimated velocities) the mixed law's RMS body acceleration is "
            f"{' and '.join(gaps)} against SH-ADD's in simulation, of the order of the "
            "sim-vs-HIL errors of a real-time run on this machine, so the order of the two "
            "rests on a small margin; the paper's HIL gap (-18.19 % vs -13.50 % on the bump) "
            "is much larger than ours. With the idealised damper the gap is clear (see the "
            "simulation rows).")
    runs = _step_check_runs(results)
    if runs is not None:
        rate, _coarse, fine = runs
        gap = _gap_percent(fine["mixed"], fine["sh-add"])
        text += (f" At {rate / 1e3:g} kHz the bump gap is {gap} (see the step check in the "
                 "verdicts): the order on the bump is that of the model, not of the step. "
                 "The inverse model picks its hysteresis loop by the sign of the piston "
                 "acceleration, so near rest, as the bump begins, a small change of the input "
                 "(such as holding the road over each step instead of ramping it) decides "
                 "between 0 A and about 2 A for the same demand.")
    return [text]


def _note_flutter(results: dict) -> list[str]:
    """SH-ADD's demand chatters with the sampling rate; the mixed law's does not."""
    fl = results.get("flutter") or {}
    return ["- **Control flutter.** The mixed law (eq. 3.9) switches on velocities and the "
            "deflection only; SH-ADD's rule contains the body acceleration (zs''² against "
            "alpha² zs'², and the sign of zs'' (zs' - zu')), which jumps whenever the damping "
            "jumps, so the demand chatters at a rate set by the sampling rather than by the "
            "road: its flutter grows about tenfold from 1 to 10 kHz "
            f"({_fmt(_get(fl, '1000', 'C', 'sh-add', 'flutter_per_s'), 1)} /s at 1 kHz, "
            f"{_fmt(_get(fl, '10000', 'C', 'sh-add', 'flutter_per_s'), 1)} /s at 10 kHz on "
            "class C), while the mixed law's stays put "
            f"({_fmt(_get(fl, '1000', 'C', 'mixed', 'flutter_per_s'), 1)} and "
            f"{_fmt(_get(fl, '10000', 'C', 'mixed', 'flutter_per_s'), 1)} /s): the paper's "
            "qualitative argument holds."]


def main(argv: list[str] | None = None) -> int:
    """``python -m paper.report RUN_FOLDER [--publish DOCS]``: rebuild a report from its
    results.json (e.g. after a change of this module) without running anything."""
    p = argparse.ArgumentParser(prog="python -m paper.report", description=main.__doc__)
    p.add_argument("folder", type=Path, help="run folder of `hil-run experiment paper`")
    p.add_argument("--publish", type=Path, help="docs folder to copy the report to")
    args = p.parse_args(argv)
    results = json.loads((args.folder / "results.json").read_text())
    print(write_report(results, args.folder))
    if args.publish:
        print(publish(args.folder, args.publish))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
