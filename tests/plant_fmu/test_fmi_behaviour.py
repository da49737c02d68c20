"""FMI behaviour shared by both versions: bad values, call sequence, logging, FMU state."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from plant_sim import Plant

FMI = [2, 3]


@pytest.mark.parametrize("fmi", FMI)
@pytest.mark.parametrize(
    ("name", "value", "words"),
    [
        ("ms", -317.5, ("ms", "> 0")),
        ("mu", 0.0, ("mu", "> 0")),
        ("ku", -1.0, ("ku", "> 0")),
        ("h_int", 0.0, ("h_int", "> 0")),
        ("h_int", -1e-4, ("h_int", "> 0")),
        ("tau", 0.0, ("tau", "> 0")),
        ("c_passive", float("nan"), ("c_passive", "finite")),
        ("current", 4.0, ("current", "I_max")),
        ("current", -0.1, ("current", "I_max")),
    ],
)
def test_bad_value_is_an_error_with_a_logged_reason(fmi: int, name: str, value: float,
                                                    words: tuple[str, ...]) -> None:
    with Plant(fmi=fmi) as p:
        with pytest.raises(FMICallException, match="status 3"):
            p.set(**{name: value})
        assert any(all(w in m for w in words) for m in p.errors()), p.messages


@pytest.mark.parametrize("fmi", FMI)
def test_bad_damper_mode(fmi: int) -> None:
    with Plant(fmi=fmi) as p:
        with pytest.raises(FMICallException):
            p.set(damper_mode=4)
        assert any("damper_mode" in m for m in p.errors())


@pytest.mark.parametrize("fmi", FMI)
@pytest.mark.parametrize(
    ("values", "words"),
    [
        ({"c_min": 4000.0}, ("c_min", "c_max")),
        ({"I_max": 1.0, "current": 0.5, "mr_alpha_b": -1e6}, ("alpha",)),
    ],
)
def test_inconsistent_parameters_fail_at_end_of_initialization(fmi: int, values: dict,
                                                               words: tuple[str, ...]) -> None:
    with Plant(fmi=fmi) as p:
        p.set(**values)
        p.fmu.enterInitializationMode()
        with pytest.raises(FMICallException):
            p.fmu.exitInitializationMode()
        assert any(all(w in m for w in words) for m in p.errors()), p.messages


@pytest.mark.parametrize("fmi", FMI)
def test_current_outside_range_during_the_run(fmi: int) -> None:
    with Plant(fmi=fmi) as p:
        p.set(damper_mode=2)
        p.init()
        p.set(current=3.5)
        p.step(1e-3)
        with pytest.raises(FMICallException):
            p.set(current=3.6)
        assert any("current" in m and "I_max" in m for m in p.errors())


@pytest.mark.parametrize("fmi", FMI)
def test_calls_in_the_wrong_state_are_rejected(fmi: int) -> None:
    with Plant(fmi=fmi) as p:
        with pytest.raises(FMICallException):
            p.step(1e-3)  # before initialization
        assert any("Illegal call sequence" in m for m in p.errors())
    with Plant(fmi=fmi) as p:
        p.init()
        with pytest.raises(FMICallException):
            p.set(ms=300.0)  # fixed parameter after initialization
        assert any("fixed parameter 'ms'" in m for m in p.errors())
    with Plant(fmi=fmi) as p:
        p.init()
        with pytest.raises(FMICallException):
            p.set(body_acc=1.0)  # an output
        assert any("'body_acc' cannot be set" in m for m in p.errors())
    with Plant(fmi=fmi) as p:
        p.init()
        with pytest.raises(FMICallException):
            p.fmu.doStep(0.5, 1e-3)  # not the model's time
        assert any("does not match" in m for m in p.errors())


@pytest.mark.parametrize("fmi", FMI)
def test_wrong_token_is_refused(fmi: int) -> None:
    with pytest.raises(Exception, match="instantiate"):
        Plant(fmi=fmi, guid="{00000000-0000-0000-0000-000000000000}")


@pytest.mark.parametrize("fmi", FMI)
def test_reset_after_error_gives_a_usable_instance(fmi: int) -> None:
    with Plant(fmi=fmi) as p:
        with pytest.raises(FMICallException):
            p.set(ms=-1.0)
        p.fmu.reset()
        if fmi == 2:
            p.fmu.setupExperiment(startTime=0.0)
        p.init()
        out = p.run(1e-3, {"zr": 0.01}, 10, ["tire_load"])
        assert out["tire_load"][0] == pytest.approx(-192000.0 * 0.01)


@pytest.mark.parametrize("fmi", FMI)
@pytest.mark.parametrize("mode", [0, 2])
def test_get_set_and_serialize_fmu_state(fmi: int, mode: int) -> None:
    dt, n = 1e-3, 200
    zr = 0.02 * np.sin(2 * np.pi * 3 * np.arange(2 * n) * dt)
    names = ["body_acc", "susp_defl", "damper_force"]
    with Plant(fmi=fmi) as p:
        p.set(damper_mode=mode)
        p.init()
        p.run(dt, {"zr": zr[:n], "current": 1.0}, n, names)
        state = p.fmu.getFMUState() if fmi == 3 else p.fmu.getFMUstate()
        blob = (p.fmu.serializeFMUState(state) if fmi == 3
                else p.fmu.serializeFMUstate(state))
        first = p.run(dt, {"zr": zr[n:], "current": 1.0}, n, names)
        t_end = p.time
        restored = (p.fmu.deserializeFMUState(blob) if fmi == 3
                    else p.fmu.deSerializeFMUstate(blob))
        (p.fmu.setFMUState if fmi == 3 else p.fmu.setFMUstate)(restored)
        p.time = t_end - n * dt
        second = p.run(dt, {"zr": zr[n:], "current": 1.0}, n, names)
    for name in names:
        np.testing.assert_array_equal(first[name], second[name])


@pytest.mark.parametrize("fmi", FMI)
def test_debug_logging_by_category(fmi: int) -> None:
    with Plant(fmi=fmi) as p:
        p.fmu.setDebugLogging(True, ["logEvents"])
        p.init()
        assert any(cat == "logEvents" and "initialized" in m for _, cat, m in p.messages)
        assert not any(cat == "logCalls" for _, cat, _m in p.messages)
        with pytest.raises(FMICallException):
            p.fmu.setDebugLogging(True, ["noSuchCategory"])
