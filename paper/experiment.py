"""``hil-run experiment paper``: reproduce the paper in one command.

Runs passive, SH-ADD and mixed on the bump road and the ISO 8608 class C road at 10 m/s

- offline ("simulation"), (a) idealised damper, c in [c_min, c_max], true velocities to the
  ECU (the paper's simulation) and (b) MR damper with the inverse model and the estimated
  velocities (the paper's HIL configuration, without the bus), when the MR coefficient file
  exists;
- in real time with the ECU process over CAN ("HIL"), in the configuration of (b), or of (a)
  while there is no MR coefficient file;

plus control flutter at 1 and 10 kHz, a sensitivity study of the bump's peak, the Fig. 4
amplitude-frequency characteristics (:mod:`paper.freq_response`) and the MR damper
characterization and fit (Figs. 7-8, :mod:`mr_rig`). Every sub-run prints one line
with its elapsed time. The report (:mod:`paper.report`) goes to the run folder; ``--publish``
(default on) also keeps its latest version in ``docs/paper-comparison.md``.
"""

from __future__ import annotations

import datetime as _dt
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ecu.mr_model import DEFAULT_PATH
from hil.config import RunConfig
from hil.errors import HilError
from hil.record.channels import load_channels
from hil.record.metrics import percent_changes, summarize
from hil.record.verdict import lost_command_frames
from hil.road import make_road
from hil.run import execute
from mr_rig import characterize as mr_rig
from paper import report
from paper.freq_response import log_frequencies, sweep

__all__ = [
    "CONTROLLERS",
    "ROADS",
    "Options",
    "SubRun",
    "absolute_check",
    "mr_available",
    "plan",
    "reductions",
    "run_paper",
    "run_subruns",
]

CONTROLLERS: tuple[str, ...] = ("passive", "sh-add", "mixed")
#: Road keys of the report -> (road name, road options, full duration [s]).
ROADS: dict[str, tuple[str, dict, float]] = {
    "bump": ("bump", {}, 5.0),
    "C": ("iso8608", {"road_class": "C"}, 60.0),
}
SENSITIVITY_RANGES: tuple[tuple[float, float], ...] = (
    (1200.0, 3500.0), (1200.0, 2500.0), (1000.0, 3000.0), (800.0, 3500.0), (1600.0, 3500.0))

RMS_WINDOWS: tuple[float, ...] = (1.0, 2.0, 3.0, 5.0)  # bump-road RMS windows [s] to compare

Say = Callable[[str], None]


@dataclass
class Options:
    """What ``experiment paper`` runs (SI units)."""

    out: Path
    rt_duration: float | None = None   # cap of every real-time run [s]
    c_duration: float = 60.0           # class C run length offline [s]
    quick: bool = False
    skip_realtime: bool = False
    seed: int = 0
    rate_hz: float = 1000.0
    flutter_rates: tuple[float, ...] = (1000.0, 10000.0)
    mr_step_check_hz: float | None = 10000.0  # the MR bump runs again at this rate (step check)
    fig4_points: int = 25
    fig4_rate_hz: float = 2000.0
    processes: int = 2
    extra_seeds: tuple[int, ...] = (1, 2, 3, 4)  # more class C roads, simulation (ideal)
    rt_retries: int = 2                # repeats of a real-time run that saw cross-talk
    skip_fig4: bool = False
    skip_mr_rig: bool = False
    publish: Path | None = None         # docs folder to copy the report to (explicit only)
    coefficients: Path | None = None    # MR coefficient file of the runs (None: shipped)
    rt_extra: dict = field(default_factory=dict)  # RunConfig fields for real-time runs
    argv: list[str] = field(default_factory=list)  # the command line, for the report

    def apply_quick(self) -> Options:
        """The --quick variant: short class C, coarse Fig. 4, short real-time runs."""
        return replace(self, c_duration=min(self.c_duration, 20.0),
                       fig4_points=min(self.fig4_points, 9), extra_seeds=(),
                       rt_duration=min(self.rt_duration or 10.0, 10.0))


@dataclass
class SubRun:
    """One bench run of the experiment."""

    column: str       # sim_ideal, sim_mr, hil, flutter_<rate>, sens_<cmin>_<cmax>
    road: str         # key of ROADS
    controller: str
    config: RunConfig

    @property
    def label(self) -> str:
        mode = "real time" if not self.config.offline else "offline"
        return (f"{self.column:<14s} {self.road:<5s} {self.controller:<8s} "
                f"{self.config.duration:5.1f} s {mode} {self.config.rate_hz / 1e3:g} kHz")


def mr_available() -> bool:
    """True when the MR inverse-model coefficient file exists."""
    return Path(DEFAULT_PATH).is_file()


def _config(road: str, controller: str, damper: str, sensors: str, duration: float,
            out: Path, *, offline: bool = True, rate_hz: float = 1000.0, seed: int = 0,
            set_values: dict | None = None, extra: dict | None = None) -> RunConfig:
    name, opts, _full = ROADS[road]
    cfg = RunConfig(road=name, road_options=dict(opts), speed=10.0, duration=duration,
                    seed=seed, controller=controller,
                    damper="passive" if controller == "passive" else damper,
                    sensors=sensors, rate_hz=rate_hz, offline=offline, compare=None,
                    out=out, overwrite=True, plots=False, quiet=True,
                    set_values=dict(set_values or {}))
    for k, v in (extra or {}).items():
        setattr(cfg, k, v)
    return cfg


def _duration(road: str, opts: Options) -> float:
    return opts.c_duration if road == "C" else ROADS[road][2]


def step_check_column(rate_hz: float) -> str:
    """The column of the MR bump runs repeated at ``rate_hz`` [Hz] (the step check)."""
    return f"sim_mr_{rate_hz:g}hz"


def hil_setting(mr: bool) -> tuple[str, str]:
    """(damper, sensors) of the HIL column and of the simulation it is compared with."""
    return ("mr", "estimated") if mr else ("ideal", "ideal")


def plan(opts: Options, mr: bool | None = None) -> list[SubRun]:
    """Every bench run of the experiment, in the order they run (offline first)."""
    mr = mr_available() if mr is None else mr
    runs_dir = opts.out / "runs"
    subs: list[SubRun] = []

    def add(column: str, road: str, ctl: str, damper: str, sensors: str, duration: float,
            **kw: object) -> None:
        out = runs_dir / f"{column}_{road}_{ctl}"
        cfg = _config(road, ctl, damper, sensors, duration, out, seed=opts.seed, **kw)
        cfg.coefficients = opts.coefficients
        subs.append(SubRun(column, road, ctl, cfg))

    for road in ROADS:
        for ctl in CONTROLLERS:
            add("sim_ideal", road, ctl, "ideal", "ideal", _duration(road, opts),
                rate_hz=opts.rate_hz)
    if mr:
        for road in ROADS:
            for ctl in CONTROLLERS:
                add("sim_mr", road, ctl, "mr", "estimated", _duration(road, opts),
                    rate_hz=opts.rate_hz)
        for road in ROADS:  # separates the damper's effect from the estimator's
            for ctl in CONTROLLERS[1:]:
                add("sim_mr_true", road, ctl, "mr", "ideal", _duration(road, opts),
                    rate_hz=opts.rate_hz)
        rate = opts.mr_step_check_hz
        if rate is not None and rate != opts.rate_hz:  # is the MR bump converged in the step?
            for ctl in CONTROLLERS:
                add(step_check_column(rate), "bump", ctl, "mr", "estimated",
                    _duration("bump", opts), rate_hz=rate)
    for seed in opts.extra_seeds:
        for ctl in CONTROLLERS:
            out = runs_dir / f"seed{seed}_C_{ctl}"
            subs.append(SubRun(f"seed_{seed}", "C", ctl, _config(
                "C", ctl, "ideal", "ideal", _duration("C", opts), out, seed=seed,
                rate_hz=opts.rate_hz, extra={"coefficients": opts.coefficients})))
    for rate in opts.flutter_rates:
        if rate == opts.rate_hz:
            continue  # the sim_ideal column is this rate
        for road in ROADS:
            for ctl in CONTROLLERS:
                add(f"flutter_{rate:g}", road, ctl, "ideal", "ideal", _duration(road, opts),
                    rate_hz=rate)
    for c_min, c_max in SENSITIVITY_RANGES[1:]:
        for ctl in ("sh-add", "mixed"):
            add(f"sens_{c_min:g}_{c_max:g}", "bump", ctl, "ideal", "ideal", 5.0,
                rate_hz=opts.rate_hz, set_values={"c_min": c_min, "c_max": c_max})
    if not opts.skip_realtime:
        damper, sensors = hil_setting(mr)
        for road in ROADS:
            dur = _duration(road, opts)
            if opts.rt_duration is not None:
                dur = min(dur, opts.rt_duration)
            for ctl in CONTROLLERS:
                add("hil", road, ctl, damper, sensors, dur, offline=False,
                    rate_hz=opts.rate_hz, extra=opts.rt_extra)
    return subs


class Progress:
    """One line per sub-run: index, what runs, elapsed time, and a key number."""

    def __init__(self, total: int, say: Say = print):
        self.total = total
        self.say = say
        self.t0 = time.perf_counter()
        self.i = 0

    def run(self, label: str, fn: Callable[[], dict], again: bool = False) -> dict:
        """Run ``fn`` under a progress line; return its result (or {"error": ...}).
        ``again``: a repeat of the previous sub-run (same number)."""
        self.i += 0 if again else 1
        width = len(str(self.total))
        head = f"[{self.i:>{width}d}/{self.total}] {label}"
        print(f"{head} ...", end="", flush=True) if self.say is print else None
        t = time.perf_counter()
        try:
            result = fn()
            note = result.get("_note", "")
        except (HilError, OSError, RuntimeError, ValueError) as exc:
            result = {"error": f"{type(exc).__name__}: {exc}"}
            note = f"FAILED: {exc}"
        dt = time.perf_counter() - t
        total = time.perf_counter() - self.t0
        tail = f" {dt:6.1f} s  (total {total:6.1f} s)  {note}".rstrip()
        if self.say is print:
            print(tail, flush=True)
        else:
            self.say(head + " ..." + tail)
        result.pop("_note", None)
        result["wall_s"] = round(dt, 3)
        return result


def _execute(sub: SubRun) -> dict:
    summary = execute(sub.config, say=lambda _m: None)
    m = summary.get("metrics") or {}
    res = {"metrics": m, "status": summary.get("status"),
           "folder": str(sub.config.out), "duration_s": sub.config.duration,
           "rate_hz": sub.config.rate_hz, "damper": sub.config.damper,
           "sensors": sub.config.sensors, "offline": sub.config.offline}
    if summary.get("stop_reason"):
        res["stop_reason"] = summary["stop_reason"]
    rt = summary.get("realtime")
    if rt:
        can_part = summary.get("can") or {}
        res["realtime"] = {"overruns": rt.get("overruns"), "ticks": rt.get("ticks"),
                           "lateness_us": rt.get("lateness_us"),
                           "failsafe_ticks": can_part.get("failsafe_ticks"),
                           "commands_used": can_part.get("commands_used"),
                           "interface": can_part.get("interface"),
                           "turnaround_us": can_part.get("turnaround_us"),
                           "frames_received": can_part.get("frames_received"),
                           "lost_command_frames": lost_command_frames(can_part)}
    note = f"body acc RMS {m['body_acc_rms']:.4f} m/s2" if m.get("body_acc_rms") else ""
    if rt:
        note += f", overruns {rt.get('overruns')}"
    res["_note"] = note
    return res


def _crosstalk(res: dict) -> int:
    """Command frames the bench counted as lost: frames of another bench on the bus."""
    return int((res.get("realtime") or {}).get("lost_command_frames") or 0)


def run_subruns(subs: list[SubRun], progress: Progress, rt_retries: int = 2,
                retry_pause_s: float = 10.0) -> dict:
    """Run the sub-runs; results as ``{column: {road: {controller: result}}}``.

    A real-time run that received foreign command frames (another bench on the same
    machine: python-can's udp_multicast shares one port) is repeated up to ``rt_retries``
    times; the discarded attempts are kept under "discarded_attempts".
    """
    out: dict = {}
    for sub in subs:
        res = progress.run(sub.label, lambda sub=sub: _execute(sub))
        discarded = []
        # the passive damper ignores commands: foreign frames cannot change its run
        while (not sub.config.offline and sub.config.damper != "passive" and _crosstalk(res)
               and len(discarded) < rt_retries):
            discarded.append({"lost_command_frames": _crosstalk(res),
                              "metrics": res.get("metrics"),
                              "overruns": (res.get("realtime") or {}).get("overruns")})
            time.sleep(retry_pause_s)
            res = progress.run(f"{sub.label} (retry {len(discarded)}: cross-talk)",
                               lambda sub=sub: _execute(sub), again=True)
        if discarded:
            res["discarded_attempts"] = discarded
        out.setdefault(sub.column, {}).setdefault(sub.road, {})[sub.controller] = res
    return out


def reductions(column: dict, passive: dict | None = None) -> dict:
    """Percent change vs passive of every metric, ``{road: {controller: {key: %}}}``.

    ``passive`` (``{road: result}``) is the baseline for a column without passive runs.
    """
    out: dict = {}
    for road, by_ctl in column.items():
        base = ((by_ctl.get("passive") or (passive or {}).get(road) or {}).get("metrics"))
        if not base:
            continue
        for ctl, res in by_ctl.items():
            if ctl == "passive" or not res.get("metrics"):
                continue
            out.setdefault(road, {})[ctl] = percent_changes(res["metrics"], base)
    return out


def window_metrics(folder: str | Path, t_end: float, c_min: float = 1200.0,
                   c_max: float = 3500.0) -> dict:
    """Metrics of a recorded run over [0, t_end] s."""
    ch = load_channels(Path(folder))
    return summarize(ch, c_min=c_min, c_max=c_max, window=(None, t_end + 1e-9))


def sim_vs_hil(runs: dict, sim_column: str) -> dict:
    """RMS body acceleration of HIL vs the simulation in the same setting, same window."""
    out: dict = {}
    hil = runs.get("hil") or {}
    sim = runs.get(sim_column) or {}
    for road, by_ctl in hil.items():
        for ctl, res in by_ctl.items():
            s = (sim.get(road) or {}).get(ctl)
            if not res.get("metrics") or not s or not s.get("metrics"):
                continue
            t_end = float(res["duration_s"])
            sm = window_metrics(s["folder"], t_end)
            h = res["metrics"]
            row = {"window_s": t_end, "sim": {k: sm[k] for k in ("body_acc_rms",
                                                                 "body_acc_peak",
                                                                 "tire_load_rms", "sws_rms")},
                   "hil": {k: h[k] for k in ("body_acc_rms", "body_acc_peak", "tire_load_rms",
                                             "sws_rms")}}
            row["error_percent"] = {k: 100.0 * (row["hil"][k] - row["sim"][k]) / row["sim"][k]
                                    for k in row["sim"]}
            rt = res.get("realtime") or {}
            row["overruns"], row["failsafe_ticks"] = rt.get("overruns"), rt.get("failsafe_ticks")
            row["lost_command_frames"] = rt.get("lost_command_frames")
            out.setdefault(road, {})[ctl] = row
    return out


def peak_analysis(column: dict, passive: dict | None = None) -> dict:
    """Bump road: which peak? Largest |a|, largest up/down value, their times, and the peak
    of the first 0.5 s (the wheel on the bump) and after it. ``passive`` is the passive
    result to compare with when the column has none."""
    out: dict = {}
    by_ctl = dict(column.get("bump") or {})
    if "passive" not in by_ctl and passive is not None:
        by_ctl = {"passive": passive, **by_ctl}
    column = {"bump": by_ctl}
    for ctl, res in by_ctl.items():
        if not res.get("folder") or "error" in res:
            continue
        ch = load_channels(Path(res["folder"]))
        t, a = ch["t"], ch["body_acc"]
        on = t <= 0.5
        k = int(np.argmax(np.abs(a)))
        out[ctl] = {"abs_peak": float(np.abs(a).max()), "t_abs_peak_s": float(t[k]),
                    "max_up": float(a.max()), "max_down": float(-a.min()),
                    "peak_to_peak": float(a.max() - a.min()),
                    "peak_on_bump": float(np.abs(a[on]).max()),
                    "peak_after_bump": float(np.abs(a[~on]).max()),
                    "damper_force_at_peak_N": float(ch["damper_force"][k]),
                    "max_damper_force_N": float(np.abs(ch["damper_force"]).max()),
                    "defl_vel_at_peak_m_s": float(ch["defl_vel"][k])}
    for ctl, row in out.items():
        ch = load_channels(Path(column["bump"][ctl]["folder"]))
        t, a = ch["t"], ch["body_acc"]
        row["rms_window"] = {f"{w:g}": float(np.sqrt(np.mean(a[t <= w + 1e-9] ** 2)))
                             for w in RMS_WINDOWS}
    base = out.get("passive")
    if base:
        for ctl, row in out.items():
            if ctl == "passive":
                continue
            row["rms_window_change_percent"] = {
                w: 100.0 * (v - base["rms_window"][w]) / base["rms_window"][w]
                for w, v in row["rms_window"].items()}
        for ctl, row in out.items():
            if ctl != "passive":
                row["change_percent"] = {key: 100.0 * (row[key] - base[key]) / base[key]
                                         for key in ("abs_peak", "max_up", "max_down",
                                                     "peak_to_peak", "peak_on_bump",
                                                     "peak_after_bump")}
    return out


def sensitivity(runs: dict) -> list[dict]:
    """Bump road reductions of RMS and peak body acceleration for several damper ranges."""
    base = runs["sim_ideal"]["bump"]["passive"]["metrics"]
    rows = []
    for c_min, c_max in SENSITIVITY_RANGES:
        col = ("sim_ideal" if (c_min, c_max) == SENSITIVITY_RANGES[0]
               else f"sens_{c_min:g}_{c_max:g}")
        row: dict = {"c_min": c_min, "c_max": c_max}
        for ctl in ("sh-add", "mixed"):
            m = ((runs.get(col) or {}).get("bump") or {}).get(ctl, {}).get("metrics")
            if m:
                row[ctl] = {k: 100.0 * (m[k] - base[k]) / base[k]
                            for k in ("body_acc_rms", "body_acc_peak")}
        rows.append(row)
    return rows


def seed_study(reds: dict, opts: Options) -> dict:
    """Class C RMS body-acceleration reductions over seeds (simulation, ideal damper)."""
    cols = {opts.seed: "sim_ideal", **{s: f"seed_{s}" for s in opts.extra_seeds}}
    out: dict = {"seeds": [], "sh-add": [], "mixed": []}
    for seed, col in cols.items():
        r = (reds.get(col) or {}).get("C") or {}
        if not r:
            continue
        out["seeds"].append(seed)
        for ctl in ("sh-add", "mixed"):
            out[ctl].append((r.get(ctl) or {}).get("body_acc_rms"))
    for ctl in ("sh-add", "mixed"):
        vals = [v for v in out[ctl] if v is not None]
        out[f"{ctl}_mean"] = float(np.mean(vals)) if vals else None
        out[f"{ctl}_std"] = float(np.std(vals, ddof=1)) if len(vals) > 1 else None
    return out


def flutter_table(runs: dict, opts: Options) -> dict:
    """Control flutter [1/s] per sample rate, road and controller (ideal damper)."""
    out: dict = {}
    for rate in opts.flutter_rates:
        col = "sim_ideal" if rate == opts.rate_hz else f"flutter_{rate:g}"
        for road, by_ctl in (runs.get(col) or {}).items():
            for ctl, res in by_ctl.items():
                m = res.get("metrics") or {}
                out.setdefault(f"{rate:g}", {}).setdefault(road, {})[ctl] = {
                    "flutter_per_s": m.get("flutter_per_s") or 0.0,
                    "body_acc_rms": m.get("body_acc_rms"),
                    "tire_load_rms": m.get("tire_load_rms"), "sws_rms": m.get("sws_rms")}
    return out


# --------------------------------------------------------------- absolute passive values


def _passive_lsim(zr: np.ndarray, dt: float, p: dict) -> dict[str, float]:
    """RMS of the linear passive quarter car's outputs for a sampled road (scipy lsim)."""
    ms, mu, ks, ku, c = p["ms"], p["mu"], p["ks"], p["ku"], p["c_passive"]
    # states zs, zu, vs, vu
    a = np.array([[0, 0, 1, 0], [0, 0, 0, 1],
                  [-ks / ms, ks / ms, -c / ms, c / ms],
                  [ks / mu, -(ks + ku) / mu, c / mu, -c / mu]])
    b = np.array([[0], [0], [0], [ku / mu]])
    cm = np.array([[-ks / ms, ks / ms, -c / ms, c / ms], [0, ku, 0, 0], [1, -1, 0, 0]])
    d = np.array([[0], [-ku], [0]])
    t = np.arange(zr.size) * dt
    from scipy import signal  # lazy: scipy costs ~0.5 s of every hil-run's start

    _, y, _ = signal.lsim((a, b, cm, d), zr, t)
    r = np.sqrt(np.mean(y * y, axis=0))
    return {"body_acc_rms": float(r[0]), "tire_load_rms": float(r[1]), "sws_rms": float(r[2])}


PAPER_PASSIVE = {"bump": {"body_acc_rms": 1.21, "tire_load_rms": 546.1, "sws_rms": 0.0254},
                 "C": {"body_acc_rms": 0.92, "tire_load_rms": 710.6, "sws_rms": 0.0116}}


def absolute_check(params: dict | None = None, seed: int = 0,
                   c_duration: float = 60.0) -> dict:
    """Can Table 3's passive row come from Table 2 at all?

    Each passive index is linear in the bump height h (and in sqrt(Gq) for the random road),
    so the height (intensity) that matches one index is a ratio; the other two indexes at
    that height are then compared with the paper's. Bump lengths 2.5-20 m and both white-noise
    readings are scanned too. Linear passive model (scipy lsim), Table 2 values.
    """
    p = {"ms": 317.5, "mu": 45.4, "ks": 20000.0, "ku": 192000.0, "c_passive": 1600.0}
    p.update(params or {})
    dt = 1e-3
    keys = ("body_acc_rms", "tire_load_rms", "sws_rms")
    out: dict = {"bump": [], "C": []}
    for length in (2.5, 5.0, 10.0, 20.0):
        road = make_road("bump", speed=10.0, height=0.10, length=length)
        t = np.arange(int(5.0 / dt)) * dt
        r = _passive_lsim(road.height(t), dt, p)
        row = {"length_m": length, "at_h_0.10": r,
               "h_to_match_m": {k: 0.10 * PAPER_PASSIVE["bump"][k] / r[k] for k in keys}}
        out["bump"].append(row)
    for noise in ("iso", "literal"):
        road = make_road("iso8608", road_class="C", speed=10.0, seed=seed,
                         duration=c_duration, noise=noise)
        t = np.arange(int(c_duration / dt)) * dt
        r = _passive_lsim(road.height(t), dt, p)
        row = {"noise": noise, "at_class_C": r,
               "gq_factor_to_match": {k: (PAPER_PASSIVE["C"][k] / r[k]) ** 2 for k in keys}}
        out["C"].append(row)
    return out


# --------------------------------------------------------------------- MR rig (Figs. 7-8)


def run_mr_rig(folder: Path, coefficients: Path | None = None) -> dict:
    """Run the MR damper characterization and fit (:mod:`mr_rig`, Figs. 7-8).

    The coefficients go to ``coefficients`` (default: ``folder/mr_coefficients.json``, so
    that the shipped file the ECU loads is not changed by an experiment).
    """
    folder.mkdir(parents=True, exist_ok=True)
    target = coefficients or folder / "mr_coefficients.json"
    fit = mr_rig.characterize(folder, coefficients_path=target, plots=True, verbose=False)
    images = sorted(str(p.relative_to(folder)) for p in folder.rglob("*.png"))
    return {"status": "ok", "folder": str(folder), "coefficients": str(target),
            "images": images, "r2_min": fit.r2_min, "nrmse_max": fit.nrmse_max,
            "meets_goal": fit.meets_goal(), "per_current": fit.quality_dict(),
            "_note": f"min R^2 {fit.r2_min:.5f}, max NRMSE {fit.nrmse_max:.5f}"}


# ------------------------------------------------------------------------------ driver


def _loadavg() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def _mr_rig_step(opts: Options, progress: Progress) -> tuple[dict | None, Options]:
    """The characterization, unless skipped. Its coefficients stay in ``--out``; when the
    shipped file is missing, the runs use them (never written into the package)."""
    if opts.skip_mr_rig and mr_available():
        return None, opts
    result = progress.run("Figs. 7-8: MR damper characterization and fit",
                          lambda: run_mr_rig(opts.out / "mr_rig"))
    fitted = result.get("coefficients")
    if not mr_available() and fitted and Path(fitted).is_file():
        opts = replace(opts, coefficients=Path(fitted))
    return result, opts


def _meta(opts: Options, mr: bool) -> dict:
    hil_damper, hil_sensors = hil_setting(mr)
    return {"started": _dt.datetime.now().isoformat(timespec="seconds"),
            "command": "hil-run experiment " + " ".join(opts.argv),
            "options": {k: (str(v) if isinstance(v, Path) else v)
                        for k, v in vars(opts).items()},
            "mr_coefficients": mr, "cpus": os.cpu_count(),
            "load_average_start": _loadavg(),
            "hil_setting": {"damper": hil_damper, "sensors": hil_sensors},
            "sim_for_hil": "sim_mr" if mr else "sim_ideal",
            "mr_step_check": (None if not mr or opts.mr_step_check_hz is None
                              or opts.mr_step_check_hz == opts.rate_hz
                              else {"column": step_check_column(opts.mr_step_check_hz),
                                    "rate_hz": opts.mr_step_check_hz})}


def _analyses(runs: dict, opts: Options, sim_for_hil: str) -> dict:
    """Reductions, seeds, flutter, peaks, sensitivity and sim vs HIL from the sub-runs."""
    out: dict = {}
    passive = {road: r["passive"] for road, r in (runs.get("sim_ideal") or {}).items()
               if "passive" in r}
    out["reductions"] = {col: reductions(runs[col], passive) for col in runs
                         if col.startswith(("sim_", "hil", "seed_"))}
    out["seeds"] = seed_study(out["reductions"], opts)
    out["flutter"] = flutter_table(runs, opts)
    base = ((runs.get("sim_ideal") or {}).get("bump") or {}).get("passive")
    out["peak"] = {col: peak_analysis(runs[col], base)
                   for col in ("sim_ideal", "sim_mr_true", "sim_mr") if col in runs}
    out["sensitivity"] = sensitivity(runs)
    if "hil" in runs:
        out["sim_vs_hil"] = sim_vs_hil(runs, sim_for_hil)
    return out


def _fig4(opts: Options) -> dict:
    fr = sweep(freq_hz=log_frequencies(opts.fig4_points), rate_hz=opts.fig4_rate_hz,
               processes=opts.processes)
    res = fr.to_json()
    res["_note"] = f"{opts.fig4_points} frequencies x 5 laws"
    return res


def run_paper(opts: Options, say: Say = print) -> dict:
    """Run everything, write the report; return the results dict (also results.json)."""
    opts.out.mkdir(parents=True, exist_ok=True)
    n_extra = 1 + (0 if opts.skip_fig4 else 1) + (0 if opts.skip_mr_rig else 1)
    progress = Progress(len(plan(opts, True)) + n_extra, say)
    say(f"experiment paper -> {opts.out}")
    mr_rig_result, opts = _mr_rig_step(opts, progress)
    mr = mr_available() or opts.coefficients is not None
    subs = plan(opts, mr)
    progress.total = len(subs) + n_extra
    say(f"{len(subs)} bench runs; MR coefficient file "
        f"{'found' if mr else 'absent: MR columns skipped, HIL uses the ideal damper'}")
    results: dict = {"meta": _meta(opts, mr)}
    if mr_rig_result is not None:
        results["mr_rig"] = mr_rig_result
    results["runs"] = run_subruns(subs, progress, opts.rt_retries)
    results.update(_analyses(results["runs"], opts, results["meta"]["sim_for_hil"]))
    results["absolute"] = progress.run("absolute passive values (linear model, lsim)",
                                       lambda: absolute_check(seed=opts.seed,
                                                              c_duration=opts.c_duration))
    if not opts.skip_fig4:
        results["fig4"] = progress.run(f"Fig. 4: sine road, {opts.fig4_points} frequencies "
                                       "0.5-20 Hz, 5 laws", lambda: _fig4(opts))
    results["meta"]["finished"] = _dt.datetime.now().isoformat(timespec="seconds")
    results["meta"]["load_average_end"] = _loadavg()
    path = report.write_report(results, opts.out)
    say(f"report: {path}")
    if opts.publish is not None:
        say(f"published: {report.publish(opts.out, opts.publish)}")
    return results
