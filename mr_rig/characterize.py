"""MR damper characterization on the test-rig FMU and the fit of the inverse model.

``hil-run characterize OUT_DIR`` (the paper's section 4.1, Figs. 7 and 8): the
``mr_damper_rig`` FMU is driven with a sinusoidal piston motion

    x = A sin(2 pi f t),  x' = A w cos(w t),  x'' = -A w^2 sin(w t)   (w = 2 pi f)

at constant coil currents 0, 0.25, ..., 3.5 A. The default A = 40 mm, f = 2 Hz gives a
peak piston velocity of 0.50 m/s, which covers the deflection velocities of the quarter
car on the class C road and the bump at 10 m/s (the fitted polynomial is only trusted on
the velocity range it was fitted on; beyond it the inverse model continues as an
equivalent damper). Each current runs ``settle_cycles`` periods first (the field lag and
the Bouc-Wen state settle), then ``cycles`` periods are recorded at the communication
step ``dt`` (by :func:`plant_fmu.rig.sine_test`, the bench's one sine driver): force,
displacement, velocity and acceleration. ``ecu.mr_fit`` fits eq. 4.1
for the upper (x'' < 0) and lower (x'' >= 0) loops; the fit quality per current is
printed; the coefficients go to ``OUT_DIR/mr_coefficients.json`` unless another path is
given (the shipped ``ecu/data/mr_coefficients.json`` is never written); the plots
(:mod:`mr_rig.plots`) go to OUT_DIR:

* ``mr_characteristics.png`` (Fig. 7): (a) position-force, (b) velocity-force, measured;
* ``mr_fit_loops.png`` (Fig. 8): measured vs fitted velocity-force, (a) upper loop,
  (b) lower loop;
* ``characterization.npz`` (the samples) and ``fit_quality.txt`` (the table printed).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np
from fmpy.fmi1 import FMICallException

from ecu.mr_fit import FitResult, fit_mr_model
from hil.errors import ConfigError, FmuError
from hil.plant.fmu import FmuPlant
from mr_rig.plots import plot_characterization
from mr_rig.records import RigRecord, RigSettings
from plant_fmu import fmu_path
from plant_fmu.errors import PlantFmuError
from plant_fmu.rig import RIG_MODEL, sine_test

#: The coefficient file characterize writes into its output folder.
COEFFICIENTS_NAME = "mr_coefficients.json"

__all__ = ["RigRecord", "RigSettings", "characterize", "measure", "plot_characterization"]


def _rig_path(settings: RigSettings, fmu: str | Path | None) -> Path:
    """The rig FMU: ``fmu`` if given, else the built one for ``settings.fmi_version``."""
    return Path(fmu) if fmu is not None else fmu_path(RIG_MODEL, settings.fmi_version)


def measure(settings: RigSettings, fmu: str | Path | None = None) -> list[RigRecord]:
    """Run the rig at every current of ``settings`` (a fresh FMU instance each).

    Each record holds the ``settings.cycles`` whole periods after settling: the shared
    driver's samples without their last point (the start of the next period).
    """
    path = _rig_path(settings, fmu)
    records = []
    for current in settings.currents:
        try:
            run = sine_test(float(current), settings.amplitude, settings.frequency,
                            settings.cycles, settings.dt,
                            settle_cycles=settings.settle_cycles, fmu=path)
        except FMICallException as exc:
            raise FmuError(f"rig run at {float(current):g} A: {exc}") from exc
        except PlantFmuError as exc:
            raise ConfigError(f"rig FMU '{path}': {exc}") from exc
        whole = slice(0, -1)
        records.append(RigRecord(float(current), run.t[whole], run.x[whole], run.v[whole],
                                 run.acc[whole], run.force[whole]))
    return records


def _rig_parameters(path: Path) -> dict[str, float | str | None]:
    """Start values of the rig FMU's parameters (SI units, as its model description)."""
    with FmuPlant(path, instance_name="rig_parameters") as plant:
        out: dict[str, float | str | None] = {}
        for name in plant.names("parameter"):
            start = plant.variable(name).start
            try:
                out[name] = float(start) if start is not None else None
            except ValueError:
                out[name] = start
        return out


def _stack(records: Sequence[RigRecord]) -> tuple[np.ndarray, ...]:
    """All records end to end: force [N], velocity [m/s], acceleration [m/s2], current [A]."""
    return tuple(
        np.concatenate([getattr(r, name) if name != "current" else np.full_like(r.t, r.current)
                        for r in records])
        for name in ("force", "v", "acc", "current")
    )


def _meta(settings: RigSettings, fmu: str | Path | None,
          parameters: dict[str, float | str | None]) -> dict:
    """What the coefficient file records of the rig run (SI units)."""
    return {
        "generated_by": "hil-run characterize",
        "rig": {
            "fmu_model": RIG_MODEL if fmu is None else Path(fmu).name,
            "motion": "x = A sin(2 pi f t)",
            **{k: (list(val) if isinstance(val, tuple) else val)
               for k, val in asdict(settings).items()},
            "peak_velocity": settings.peak_velocity,
            "parameters": parameters,
        },
    }


def characterize(
    out_dir: str | Path,
    settings: RigSettings | None = None,
    coefficients_path: str | Path | None = None,
    fmu: str | Path | None = None,
    plots: bool = True,
    verbose: bool = True,
) -> FitResult:
    """Measure, fit, write the coefficient file and the plots; returns the fit.

    ``coefficients_path`` defaults to ``out_dir/mr_coefficients.json``: the shipped file the
    ECU loads by default is never written (use the new one with ``--coefficients``).
    """
    settings = settings or RigSettings()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = _rig_path(settings, fmu)
    parameters = _rig_parameters(path)  # first: a bad FMU fails here with a ConfigError
    records = measure(settings, path)
    force, v, acc, current = _stack(records)
    result = fit_mr_model(force, v, acc, current, i_max=float(max(settings.currents)),
                          meta=_meta(settings, fmu, parameters))
    target = Path(coefficients_path) if coefficients_path else out / COEFFICIENTS_NAME
    written = result.model.to_file(target)
    report = result.report()
    (out / "fit_quality.txt").write_text(report + "\n", encoding="utf-8")
    np.savez_compressed(
        out / "characterization.npz", force=force, v=v, acc=acc, current=current,
        x=np.concatenate([r.x for r in records]),
    )
    if verbose:
        print(f"MR damper rig: A = {settings.amplitude * 1e3:.1f} mm, f = "
              f"{settings.frequency:g} Hz, peak velocity {settings.peak_velocity:.3f} m/s")
        print(report)
        print(f"coefficients: {written} (use them with --coefficients {written})")
    if plots:
        for p in plot_characterization(records, result, out):
            if verbose:
                print(f"plot: {p}")
    return result
