"""The hysteretic MR damper, through the mr_damper_rig and quarter_car FMUs."""

from __future__ import annotations

import numpy as np
import pytest
from plant_sim import Plant

from plant_fmu.rig import sine_test

C_MIN, C_MAX, I_MAX, TAU = 1200.0, 3500.0, 3.5, 0.015
FREQ = 2.0


def _last_cycle(run):
    m = run.t >= run.t[-1] - 1 / FREQ - 1e-9
    return run.x[m], run.v[m], run.force[m]


@pytest.mark.parametrize("v_peak", [0.05, 0.2, 0.5])
def test_force_range_brackets_the_ideal_damper(v_peak: float) -> None:
    """0 A stays at or below c_min v, 3.5 A reaches at least c_max v (sinusoidal rig
    motion at 2 Hz, force at the peak velocity)."""
    amp = v_peak / (2 * np.pi * FREQ)
    f_off = sine_test(0.0, amp, FREQ).force_at_peak_velocity()
    f_on = sine_test(I_MAX, amp, FREQ).force_at_peak_velocity()
    assert 0 < f_off[0] <= C_MIN * v_peak and 0 > f_off[1] >= -C_MIN * v_peak
    assert f_on[0] >= C_MAX * v_peak and f_on[1] <= -C_MAX * v_peak


def test_force_grows_with_current() -> None:
    amp = 0.2 / (2 * np.pi * FREQ)
    forces = [sine_test(i, amp, FREQ).force_at_peak_velocity()[0]
              for i in np.linspace(0.0, I_MAX, 8)]
    assert np.all(np.diff(forces) > 0.02 * forces[-1])


@pytest.mark.parametrize("current", [0.0, 1.0, 3.5])
def test_loops_show_hysteresis(current: float) -> None:
    """The F-x loop encloses the dissipated energy (> 0) and the F-v loop has an area
    (a memoryless damper, viscous or friction, would have none)."""
    run = sine_test(current, 0.2 / (2 * np.pi * FREQ), FREQ)
    x, v, f = _last_cycle(run)
    work = float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(x)))
    assert work > 0  # F resists the motion (F = c v for a linear damper): energy goes in
    area_fv = abs(0.5 * np.sum(v[:-1] * f[1:] - v[1:] * f[:-1]))
    assert area_fv > 0.1 * np.ptp(f) / 2 * np.ptp(v) / 2
    # upper and lower branches differ at the same velocity (accelerating vs decelerating)
    acc = np.gradient(v)
    up = np.interp(0.0, *_sorted(v[acc > 0], f[acc > 0]))
    down = np.interp(0.0, *_sorted(v[acc < 0], f[acc < 0]))
    assert down - up > 0.05 * np.ptp(f)


def _sorted(v: np.ndarray, f: np.ndarray):
    i = np.argsort(v)
    return v[i], f[i]


def test_field_lags_current_step_by_tau() -> None:
    """A 0 -> 2 A step at constant piston velocity: the field (and the force) follow with
    a first-order lag, 63 % at about tau."""
    dt, v0 = 2.5e-4, 0.1
    n0, n = 200, 600
    t = np.arange(n) * dt
    with Plant("mr_damper_rig") as p:
        p.init()
        cur = np.where(np.arange(n) < n0, 0.0, 2.0)
        out = p.run(dt, {"defl": v0 * t, "defl_vel": v0, "current": cur}, n,
                    ["damper_force", "field_current"])
    ts = t[n0:] - t[n0]
    field = out["field_current"][n0:-1]
    np.testing.assert_allclose(field, 2.0 * (1 - np.exp(-ts / TAU)), rtol=1e-6, atol=1e-9)
    force = out["damper_force"][n0:-1]
    f0, f1 = force[0], force[-1]
    t63 = ts[np.argmax(force >= f0 + 0.632 * (f1 - f0))]
    assert f1 > 2 * f0 > 0
    assert t63 == pytest.approx(TAU, rel=0.35)


def test_quarter_car_mr_field_follows_current() -> None:
    dt, n = 1e-3, 100
    with Plant() as p:
        p.set(damper_mode=2)
        p.init()
        out = p.run(dt, {"current": 3.0, "zr": 0.0}, n, ["field_current", "body_acc"])
    k = int(round(TAU / dt))
    assert out["field_current"][k] == pytest.approx(3.0 * (1 - np.exp(-1)), rel=1e-6)
    assert np.all(out["body_acc"] == 0.0)  # no road, no motion: the plant stays at rest


def test_mr_mode_damps_a_bump_harder_with_more_current() -> None:
    from plant_sim import bump_road

    dt, n = 1e-3, 2000
    zr = bump_road(np.arange(n) * dt)
    peaks = []
    for current in (0.0, 1.0, 3.5):
        with Plant() as p:
            p.set(damper_mode=2)
            p.init()
            out = p.run(dt, {"zr": zr, "current": current}, n, ["susp_defl"])
        peaks.append(np.abs(out["susp_defl"]).max())
    assert peaks[0] > peaks[1] > peaks[2]


def _two_fmu_plant(dt: float, t_end: float, current: float) -> dict[str, np.ndarray]:
    """quarter_car (damper_mode 3) + mr_damper_rig as its damper, coupled every dt."""
    from plant_sim import bump_road

    n = int(round(t_end / dt))
    zr = bump_road(np.arange(n) * dt)
    acc, defl = np.empty(n + 1), np.empty(n + 1)
    with Plant() as car, Plant("mr_damper_rig") as rig:
        car.set(damper_mode=3)
        rig.set(current=current)
        car.init()
        rig.init()
        for k in range(n + 1):
            car.set(zr=zr[min(k, n - 1)])
            x, v = car.get("susp_defl", "defl_vel")
            rig.set(defl=x, defl_vel=v)
            car.set(ext_damper_force=rig.get("damper_force")[0])
            acc[k], defl[k] = car.get("body_acc")[0], x
            if k < n:
                car.step(dt)
                rig.step(dt)
    return {"body_acc": acc, "susp_defl": defl}


def test_rig_fmu_as_the_damper_of_a_two_fmu_plant() -> None:
    """The rig FMU coupled to the quarter car reproduces the built-in MR mode; the
    coupling error (force held over a step) shrinks in proportion to the step."""
    from plant_sim import bump_road

    t_end, current = 1.0, 1.5
    errors = []
    for dt in (1e-3, 2e-4):
        n = int(round(t_end / dt))
        two = _two_fmu_plant(dt, t_end, current)
        with Plant() as p:
            p.set(damper_mode=2, current=current)  # field settled at the start, as in the rig
            p.init()
            one = p.run(dt, {"zr": bump_road(np.arange(n) * dt), "current": current}, n,
                        ["body_acc", "susp_defl"])
        for name in ("body_acc", "susp_defl"):
            rms = np.sqrt(np.mean(one[name] ** 2))
            assert np.sqrt(np.mean(two[name] ** 2)) == pytest.approx(rms, rel=5e-3)
        errors.append(np.max(np.abs(two["body_acc"] - one["body_acc"])))
    assert errors[1] < 0.3 * errors[0]
