"""``hil-run experiment hil-error``: where a HIL run's difference from the simulation comes
from, cause by cause.

The simulation is the paper's HIL configuration offline (MR damper, inverse model,
estimated velocities) with perfect sensors, plain floats and an ECU that answers each sample
at once. Each cause is then switched on alone (the DBC's scaling of the frames; each effect
of the ``typical`` sensors; an ECU compute delay; an ECU on its own clock), then all
together offline, then the real-time bench (the ECU process over CAN) with perfect sensors
(the bench's own timing) and with everything. For each run the change in RMS body
acceleration against the simulation is reported beside the paper's 5.05 % (bump) and 4.26 %
(class C), and for the offline runs the ECU's velocity estimates against the true
velocities (the estimator re-run on exactly what the ECU was given). No value is tuned to
the paper: the sensors are the data-sheet presets of :mod:`hil.sensors`, the ECU timing the
values of :data:`ECU_DELAY_S` and :data:`ECU_PERIOD_S`.
"""

from __future__ import annotations

import datetime as _dt
import json
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from can_protocol import FrameCodec
from can_protocol.signals import SENSOR_SIGNALS
from ecu.estimation import ComplementaryEstimator, noise_bound
from hil.config import RunConfig
from hil.ecu_link.in_process import FrameScaling
from hil.errors import HilError
from hil.record.channels import load_channels
from hil.record.summary import json_default
from hil.run import execute
from hil.sensors import PRESETS, SensorFrontEnd, SensorModel

__all__ = ["CAUSES", "Cause", "ErrorOptions", "estimator_errors", "run_hil_error"]

ROADS: dict[str, tuple[str, dict, float]] = {"bump": ("bump", {}, 5.0),
                                            "C": ("iso8608", {"road_class": "C"}, 60.0)}
PAPER_ERROR = {"bump": 5.05, "C": 4.26}  # % simulation vs test, RMS body acc (Fig. 10)
#: ECU compute delay of the budget [s]: one 1 ms control period plus two CAN frames at
#: 500 kbit/s (about 0.25 ms each); 1.5 ms in all.
ECU_DELAY_S = 1.5e-3
#: The ECU's own task period [s]: 2 ms (a 500 Hz control task; an assumption, no data sheet),
#: on its own clock (half a bench step off).
ECU_PERIOD_S = 2.0e-3
TYPICAL = PRESETS["typical"]
VELOCITIES = ("body_vel", "wheel_vel", "defl_vel")

Say = Callable[[str], None]


@dataclass(frozen=True)
class Cause:
    """One row of the budget: what is switched on, offline or in real time."""

    key: str
    title: str
    config: dict = field(default_factory=dict)  # RunConfig fields over the simulation's
    sensors: SensorModel | None = None  # written to a TOML file when not a preset


def _effect(effect: str, title: str) -> Cause:
    return Cause(f"sensor_{effect}", title, sensors=TYPICAL.only(effect))


CAUSES: tuple[Cause, ...] = (
    Cause("dbc", "DBC scaling of every frame", {"frame_scaling": True}),
    _effect("noise_density", "accelerometer / height-sensor noise"),
    _effect("bias", "constant bias (zero-g offset)"),
    _effect("bias_drift", "bias drift (temperature)"),
    _effect("bandwidth_hz", "anti-alias filter bandwidth"),
    _effect("resolution", "converter resolution"),
    _effect("range", "converter range"),
    _effect("jitter_s", "sampling jitter"),
    Cause("sensors_typical", "all typical sensor effects + DBC",
          {"frame_scaling": True, "sensor_model": "typical"}),
    Cause("sensors_worst", "all worst-case sensor effects + DBC",
          {"frame_scaling": True, "sensor_model": "worst"}),
    Cause("ecu_delay", f"ECU compute delay {ECU_DELAY_S * 1e3:g} ms",
          {"ecu_compute_delay_s": ECU_DELAY_S}),
    Cause("ecu_period", f"ECU on its own {ECU_PERIOD_S * 1e3:g} ms clock",
          {"ecu_period_s": ECU_PERIOD_S}),
    Cause("all_offline", "all together, offline (typical sensors)",
          {"frame_scaling": True, "sensor_model": "typical",
           "ecu_compute_delay_s": ECU_DELAY_S, "ecu_period_s": ECU_PERIOD_S}),
    Cause("hil_perfect", "real time, perfect sensors (the bench's own timing)",
          {"offline": False, "frame_scaling": True}),  # the bus's frames are always scaled
    Cause("hil_all", "real time, all together (typical sensors, ECU delay and clock)",
          {"offline": False, "frame_scaling": True, "sensor_model": "typical",
           "ecu_compute_delay_s": ECU_DELAY_S, "ecu_period_s": ECU_PERIOD_S}),
)


@dataclass
class ErrorOptions:
    """What ``experiment hil-error`` runs (SI units)."""

    out: Path
    controller: str = "mixed"
    c_duration: float = 60.0
    rt_duration: float | None = None  # cap of the real-time runs [s]
    skip_realtime: bool = False
    seed: int = 0
    rt_extra: dict = field(default_factory=dict)  # RunConfig fields (bus) of real-time runs


def _base_config(road: str, opts: ErrorOptions, out: Path) -> RunConfig:
    name, road_opts, full = ROADS[road]
    return RunConfig(road=name, road_options=dict(road_opts), speed=10.0,
                     duration=opts.c_duration if road == "C" else full, seed=opts.seed,
                     controller=opts.controller, damper="mr", sensors="estimated",
                     offline=True, compare=None, plots=False, quiet=True, out=out,
                     overwrite=True, frame_scaling=False)


def _config(cause: Cause | None, road: str, opts: ErrorOptions) -> RunConfig:
    key = "simulation" if cause is None else cause.key
    cfg = _base_config(road, opts, opts.out / "runs" / f"{road}_{key}")
    if cause is None:
        return cfg
    cfg = replace(cfg, **cause.config)
    if cause.sensors is not None:
        cfg.sensor_model = str(_write_model(cause.sensors, opts.out / "sensor_models"))
    if not cfg.offline:
        cfg = replace(cfg, **opts.rt_extra)
        if opts.rt_duration is not None:
            cfg.duration = min(cfg.duration, opts.rt_duration)
    return cfg


def _write_model(model: SensorModel, folder: Path) -> Path:
    """A sensor model as the TOML file ``--sensor-model`` reads."""
    folder.mkdir(parents=True, exist_ok=True)
    lines = [f"seed = {model.seed}"]
    for name, spec in model.channels.items():
        lines.append(f"[{name}]")
        for key, value in vars(spec).items():
            if value not in (0.0, None):
                lines.append(f"{key} = {float(value)!r}")
    path = folder / f"{model.name.replace(':', '_')}.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def estimator_errors(cfg: RunConfig, model: SensorModel) -> dict:
    """The ECU's velocity estimates against the true velocities of an offline run: the
    estimator re-run on what the ECU was given (the standstill at rest through the same
    sensors, seeded alike, then each recorded reading, through the DBC when the run scaled
    frames).
    RMS error, its mean over the second half (a drift would show there), both [m/s], and
    the error in per cent of the true RMS."""
    ch = load_channels(Path(cfg.out))
    h = 1.0 / cfg.rate_hz
    meas = np.column_stack([ch[f"{n}_meas"] for n in SENSOR_SIGNALS])
    front, rest = SensorFrontEnd(model, h), dict.fromkeys(SENSOR_SIGNALS, 0.0)
    n_still = int(round(cfg.standstill_s / h))
    still = [front.measure(rest, (j - n_still) * h) for j in range(n_still + 1)]
    rows = np.vstack([[[r[n] for n in SENSOR_SIGNALS] for r in still], meas])
    if cfg.frame_scaling:
        scaling = FrameScaling(FrameCodec())
        frames = [scaling.through("Sensors", dict(zip(SENSOR_SIGNALS, r, strict=True)))
                  for r in rows]
        rows = np.array([[f[n] for n in SENSOR_SIGNALS] for f in frames])
    est = ComplementaryEstimator()
    out = np.array([[v for k, v in est.update(*r, h).items() if k in VELOCITIES]
                    for r in rows])[n_still + 1:]
    half = slice(len(out) // 2, None)
    result = {}
    for i, name in enumerate(VELOCITIES):
        err = out[:, i] - ch[name]
        result[name] = {"rms_error": _rms(err), "mean_error_2nd_half": float(np.mean(err[half])),
                        "percent_of_rms": 100.0 * _rms(err) / _rms(ch[name])}
    return result


def _one(cause: Cause | None, road: str, opts: ErrorOptions, say: Say) -> dict:
    cfg = _config(cause, road, opts)
    label = "simulation" if cause is None else cause.key
    try:
        summary = execute(cfg, say=lambda _m: None)
    except HilError as exc:
        say(f"  {road:4s} {label:22s} FAILED: {exc}")
        return {"error": str(exc)}
    m = summary.get("metrics") or {}
    res = {"body_acc_rms": m.get("body_acc_rms"), "status": summary.get("status"),
           "folder": str(cfg.out), "offline": cfg.offline, "duration_s": cfg.duration}
    if cfg.offline and m and cfg.ecu_period_s is None:  # re-run: one update per sample
        model = (cause.sensors if cause and cause.sensors
                 else PRESETS.get(cfg.sensor_model, PRESETS["perfect"]))
        res["estimator"] = estimator_errors(cfg, model)
    rt = summary.get("realtime")
    if rt:
        res["realtime"] = {"overruns": rt.get("overruns"), "ticks": rt.get("ticks"),
                           "failsafe_ticks": (summary.get("can") or {}).get("failsafe_ticks")}
    say(f"  {road:4s} {label:22s} RMS body acc {res['body_acc_rms']:.5f} m/s2")
    return res


def _window_rms(folder: str, t_end: float) -> float:
    ch = load_channels(Path(folder))
    return _rms(ch["body_acc"][ch["t"] <= t_end + 1e-9])


def _changes(results: dict) -> None:
    """Per cent change of RMS body acceleration vs the simulation, over the same window."""
    for rows in results["roads"].values():
        sim = rows["simulation"]
        for key, row in rows.items():
            if key == "simulation" or row.get("body_acc_rms") is None:
                continue
            ref = _window_rms(sim["folder"], row["duration_s"])
            row["change_percent"] = 100.0 * (row["body_acc_rms"] - ref) / ref


def bound(model: SensorModel) -> dict[str, float]:
    """The estimator's noise bound [m/s] for a model's noise densities (docs/sensors.md)."""
    ch = model.channels
    return noise_bound(ComplementaryEstimator(), ch["body_acc"].noise_density,
                       ch["wheel_acc"].noise_density, ch["susp_defl"].noise_density)


def run_hil_error(opts: ErrorOptions, say: Say = print) -> dict:
    """Run the budget; write results.json and report.md into ``opts.out``; the results."""
    opts.out.mkdir(parents=True, exist_ok=True)
    causes = [c for c in CAUSES if not (opts.skip_realtime and c.config.get("offline") is False)]
    say(f"experiment hil-error -> {opts.out}: {len(causes) + 1} runs per road, "
        f"{opts.controller}")
    results: dict = {"started": _dt.datetime.now().isoformat(timespec="seconds"),
                     "controller": opts.controller, "paper_error_percent": PAPER_ERROR,
                     "titles": {c.key: c.title for c in causes},
                     "noise_bound_m_s": {n: bound(PRESETS[n]) for n in ("typical", "worst")},
                     "roads": {}}
    for road in ROADS:
        rows = {"simulation": _one(None, road, opts, say)}
        for cause in causes:
            rows[cause.key] = _one(cause, road, opts, say)
        results["roads"][road] = rows
    _changes(results)
    results["finished"] = _dt.datetime.now().isoformat(timespec="seconds")
    (opts.out / "results.json").write_text(json.dumps(results, indent=1, default=json_default))
    path = opts.out / "report.md"
    path.write_text(report(results))
    say(f"report: {path}")
    return results


def report(results: dict) -> str:
    """The budget as Markdown: change per cause, then the estimator's errors."""
    roads = list(results["roads"])
    lines = [f"# HIL vs simulation: the error budget ({results['controller']})", "",
             f"Run {results['started']} to {results['finished']}. Change in RMS body "
             "acceleration against the simulation (offline, MR damper, estimated velocities, "
             "perfect sensors, plain floats), same window.", "",
             "| cause | " + " | ".join(f"{r} [%]" for r in roads) + " |",
             "|---|" + "---:|" * len(roads)]
    for key, title in results["titles"].items():
        cells = [_pct(results["roads"][r].get(key, {}).get("change_percent")) for r in roads]
        lines.append(f"| {title} | " + " | ".join(cells) + " |")
    lines.append("| *paper, simulation vs test* | "
                 + " | ".join(f"{results['paper_error_percent'][r]:.2f}" for r in roads) + " |")
    quality = [f"{r} {key}: {q['overruns']} overruns, {q['failsafe_ticks']} failsafe ticks in "
               f"{q['ticks']} ticks" for r in roads for key, row in results["roads"][r].items()
               if (q := row.get("realtime"))]
    if quality:
        lines += ["", "Real-time quality of the real-time rows (a failsafe tick applies the "
                  "passive current instead of the ECU's): " + "; ".join(quality) + "."]
    lines += ["", "ECU velocity estimates against the true velocities (offline runs): RMS "
              "error in % of the true RMS (body / wheel / deflection velocity), and the mean "
              "error over the second half [mm/s] (a drift would show there).", "",
              "| run | " + " | ".join(f"{r} RMS error [%] | {r} mean [mm/s]" for r in roads)
              + " |", "|---|" + "---:|---:|" * len(roads)]
    for key in ["simulation", *results["titles"]]:
        cells = []
        for r in roads:
            e = results["roads"][r].get(key, {}).get("estimator")
            cells += (["-", "-"] if not e else [
                " / ".join(f"{e[v]['percent_of_rms']:.2f}" for v in VELOCITIES),
                " / ".join(f"{1e3 * e[v]['mean_error_2nd_half']:+.2f}" for v in VELOCITIES)])
        if any(c != "-" for c in cells):
            title = results["titles"].get(key, "simulation")
            lines.append(f"| {title} | " + " | ".join(cells) + " |")
    nb = results["noise_bound_m_s"]
    lines += ["", "Noise bound of the estimator (continuous filters, `ecu.estimation."
              "noise_bound`) for the presets' noise densities [mm/s RMS, body / wheel / "
              "deflection velocity]: " + "; ".join(
                  f"{n} " + " / ".join(f"{1e3 * b[v]:.2f}" for v in VELOCITIES)
                  for n, b in nb.items()) + ".", ""]
    return "\n".join(lines)


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{x:+.2f}"
