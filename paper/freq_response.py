"""Amplitude-frequency characteristics of the quarter car (the paper's Fig. 4).

A sinusoidal road zr = A sin(2 pi f t) drives the plant FMU with a control law in the loop
(the offline machinery of the bench: same FMU, same ECU code, one-tick actuation delay).
After a settling time the outputs are measured over an integer number of periods and the
gain is the steady-state RMS ratio

    gain = RMS(output) / RMS(zr)

in 1/s^2 for body acceleration, N/m for the dynamic tire load ku (zu - zr) and 1 (m/m) for
the suspension working space zs - zu. The bench gives the plant the road's slope over each
step (``zr_rate``), so the plant integrates the road linearly interpolated between ticks and
its outputs, the tire load ku (zu - zr) included, are those of the step's end against the
road at that time. For a linear plant the gain is |H(j 2 pi f)|. The switching
laws with the idealised damper give a force c(state) (zs' - zu') whose c depends only on the
signs and ratios of the states, so the loop is homogeneous of degree one and the RMS ratio does
not depend on A (checked by a test); with the MR damper it would.

:func:`passive_gains` gives the analytic passive transfer functions for the check.
"""

from __future__ import annotations

import math
import multiprocessing as mp
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hil.config import RunConfig
from hil.ecu_link.command import ActuatorCommand, EcuLink
from hil.ecu_link.in_process import ConstantLink, InProcessLink
from hil.ecu_link.offline_ecu import build_offline_core
from hil.errors import ConfigError
from hil.loop.tick import PlantLoop, channel_layout
from hil.plant.factory import DAMPERS, default_fmu, open_plant, plant_parameters
from hil.record.channels import ChannelRecorder
from hil.road import SineRoad

__all__ = [
    "FIG4_LAWS",
    "GAIN_UNITS",
    "FreqResponse",
    "log_frequencies",
    "measure_gain",
    "passive_gains",
    "sweep",
]

#: The laws of Fig. 4.
FIG4_LAWS: tuple[str, ...] = ("passive", "wv", "wc", "mixed", "sh-add")
#: Gains and their units.
GAIN_UNITS: dict[str, str] = {"body_acc": "1/s2", "tire_load": "N/m", "susp_defl": "m/m"}

SETTLE_S = 3.0      # settling time at least [s] (body mode decays with ~0.4 s)
SETTLE_PERIODS = 2  # and at least this many periods
MEASURE_S = 2.0     # measurement window at least [s]
MEASURE_PERIODS = 2  # and at least this many whole periods


def log_frequencies(n: int = 25, f_lo: float = 0.5, f_hi: float = 20.0) -> np.ndarray:
    """``n`` log-spaced frequencies [Hz] from f_lo to f_hi."""
    if n < 2 or not 0 < f_lo < f_hi:
        raise ConfigError(f"need n >= 2 and 0 < f_lo < f_hi, got {n}, {f_lo}, {f_hi}")
    return np.geomspace(f_lo, f_hi, n)


def passive_gains(freq: np.ndarray | float, ms: float = 317.5, mu: float = 45.4,
                  ks: float = 20000.0, ku: float = 192000.0,
                  c: float = 1600.0) -> dict[str, np.ndarray]:
    """Analytic |H(j 2 pi f)| of the linear passive quarter car for the three outputs.

    From ms zs'' = -ks (zs - zu) - c (zs' - zu') and
    mu zu'' = ks (zs - zu) + c (zs' - zu') - ku (zu - zr), solved per frequency [Hz].
    """
    f = np.atleast_1d(np.asarray(freq, dtype=float))
    s = 2j * np.pi * f
    k = ks + c * s
    a11, a12 = ms * s**2 + k, -k
    a21, a22 = -k, mu * s**2 + k + ku
    det = a11 * a22 - a12 * a21
    zs = -a12 * ku / det    # Cramer's rule with right-hand side (0, ku zr), zr = 1
    zu = a11 * ku / det
    return {"body_acc": np.abs(s**2 * zs), "tire_load": np.abs(ku * (zu - 1.0)),
            "susp_defl": np.abs(zs - zu)}


def _windows(freq: float, rate_hz: float) -> tuple[int, int]:
    """(settle ticks, measure ticks) for a frequency, the measure span whole periods."""
    period = 1.0 / freq
    settle = max(SETTLE_S, SETTLE_PERIODS * period)
    n_per = max(MEASURE_PERIODS, math.ceil(MEASURE_S / period))
    return int(round(settle * rate_hz)), int(round(n_per * period * rate_hz))


def measure_gain(law: str, freq: float, *, amplitude: float = 0.01, rate_hz: float = 2000.0,
                 fmu: Path | None = None, set_values: dict | None = None,
                 damper: str = "ideal") -> dict[str, float]:
    """Steady-state RMS gains (keys :data:`GAIN_UNITS`) of ``law`` at ``freq`` [Hz].

    ``damper`` is "ideal" (c in [c_min, c_max]) for the laws; the passive law always runs
    the FMU's passive damper (c_passive). ``amplitude`` is the road amplitude A [m].
    """
    fmu = Path(fmu) if fmu else default_fmu()
    set_values = dict(set_values or {})
    params = plant_parameters(fmu, set_values)
    h = 1.0 / rate_hz
    n_settle, n_meas = _windows(freq, rate_hz)
    n_ticks = n_settle + n_meas
    road = SineRoad(amplitude=amplitude, freq=freq, duration=n_ticks * h)
    names, units = channel_layout()
    rec = ChannelRecorder(None, names, units, n_ticks)
    mode = "passive" if law == "passive" else damper
    start = {"damper_mode": DAMPERS[mode], **set_values}
    plant, binding = open_plant(fmu)
    with plant:
        plant.initialize(0.0, {**binding.parameters, **start})
        if law == "passive":
            link: EcuLink = ConstantLink(ActuatorCommand(0.0, params.get("c_passive", 1600.0)))
            needs: frozenset[str] = frozenset()
        else:
            config = RunConfig(controller=law, damper=damper, sensors="ideal")
            core = build_offline_core(config, params)
            link = InProcessLink(core, h, ideal_sensors=True)
            needs = core.needs
        loop = PlantLoop(plant, road.height, link, rec, h, binding=binding,
                         needs=needs)
        link.start(loop.initial_outputs(), 0.0)
        for k in range(n_ticks):
            loop.tick(k)
    sl = slice(n_settle, n_ticks)
    zr = road.height(rec.column("t")[sl])
    out = {k: rec.column(k)[sl] for k in ("body_acc", "susp_defl", "tire_load")}
    zr_rms = float(np.sqrt(np.mean(zr * zr)))
    return {key: float(np.sqrt(np.mean(v * v))) / zr_rms for key, v in out.items()}


@dataclass
class FreqResponse:
    """Measured gains: ``gains[law][output]`` is an array over ``freq_hz``."""

    freq_hz: np.ndarray
    gains: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    amplitude: float = 0.01
    rate_hz: float = 2000.0

    def to_json(self) -> dict:
        """JSON-ready dict (lists), with the analytic passive gains beside."""
        analytic = passive_gains(self.freq_hz)
        return {"definition": "steady-state RMS(output) / RMS(zr), sine road, "
                              "integer number of periods after settling",
                "units": GAIN_UNITS, "amplitude_m": self.amplitude, "rate_hz": self.rate_hz,
                "freq_hz": self.freq_hz.tolist(),
                "gains": {law: {k: v.tolist() for k, v in g.items()}
                          for law, g in self.gains.items()},
                "passive_analytic": {k: v.tolist() for k, v in analytic.items()}}


def _job(args: tuple) -> tuple[str, int, dict[str, float]]:
    law, i, f, kw = args
    return law, i, measure_gain(law, f, **kw)


def sweep(laws: Sequence[str] = FIG4_LAWS, freq_hz: Sequence[float] | None = None, *,
          amplitude: float = 0.01, rate_hz: float = 2000.0, processes: int = 2,
          fmu: Path | None = None, progress: Callable[[str], None] | None = None) -> FreqResponse:
    """Measure every law at every frequency (in ``processes`` worker processes)."""
    freqs = np.asarray(log_frequencies() if freq_hz is None else freq_hz, dtype=float)
    kw = {"amplitude": amplitude, "rate_hz": rate_hz, "fmu": fmu}
    jobs = [(law, i, float(f), kw) for law in laws for i, f in enumerate(freqs)]
    gains = {law: {k: np.full(freqs.size, np.nan) for k in GAIN_UNITS} for law in laws}
    if processes > 1:
        # fork: workers need not re-import the caller's main module; each opens its own FMU
        method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
        with mp.get_context(method).Pool(processes) as pool:
            results = pool.imap_unordered(_job, jobs)
            _collect(results, gains, len(jobs), progress)
    else:
        _collect(map(_job, jobs), gains, len(jobs), progress)
    return FreqResponse(freqs, gains, amplitude, rate_hz)


def _collect(results, gains: dict, n: int, progress: Callable[[str], None] | None) -> None:
    for done, (law, i, g) in enumerate(results, 1):
        for k, v in g.items():
            gains[law][k][i] = v
        if progress is not None and (done % 25 == 0 or done == n):
            progress(f"{done}/{n} points")
