"""The ECU core compiled (``ecu/c/ecu_core.c``): the same commands as :class:`EcuCore`,
bit for bit, at a fraction of the cost a tick.

The Python classes stay the definition of every law; the C form is written operation for
operation after them and tested against them (tests/ecu/test_compiled_core.py). What it
covers: the complementary and the ideal estimator, every law of :mod:`ecu.laws`, the inverse
MR model or none. :func:`compiled_form` says why a core has no compiled form (an estimator
or a law it does not know); :class:`CompiledCore` copies the state of a Python core in and out, so a
run can start in Python and go on compiled.
"""

from __future__ import annotations

import ctypes
import dataclasses
from collections.abc import Callable, Sequence
from pathlib import Path

from can_protocol.signals import SENSOR_SIGNALS, TRUE_VEL_SIGNALS
from ecu import laws
from ecu.core import Command, EcuCore
from ecu.estimation import ComplementaryEstimator, IdealEstimator, ObserverState
from ecu.mr_model import MRInverseModel
from native_lib import check_layout, load_library, read_layout

__all__ = ["C_DIR", "MEASUREMENT", "MEASUREMENT_IDEAL", "SOURCES", "CompiledCore",
           "EcuCoreStruct", "check_library", "compiled_form", "layout", "library"]

C_DIR = Path(__file__).resolve().parent / "c"
SOURCES = (C_DIR / "ecu_core.c",)
#: The measurement the compiled core takes, in its order (ecu_core.h: ECU_BODY_ACC ...);
#: an ideal core takes the true velocities after it.
MEASUREMENT = SENSOR_SIGNALS
MEASUREMENT_IDEAL = SENSOR_SIGNALS + TRUE_VEL_SIGNALS
#: The command ecu_core_step writes: current [A], c_demand [N.s/m], force [N] (a Command).
_N_CMD = 3
_c_double, _c_int32, _c_int64 = ctypes.c_double, ctypes.c_int32, ctypes.c_int64


class EstimatorStruct(ctypes.Structure):
    """``ecu_estimator``: gains, then state."""
    _fields_ = [*((n, _c_double) for n in ("l1", "l2", "l3", "h1", "h2", "calibration_s")),
                ("started", _c_int32), ("has_offset", _c_int32), ("cal_n", _c_int64),
                *((n, _c_double) for n in ("elapsed", "x", "v", "b", "p", "w", "a_rel",
                                            "a_body", "offset", "cal_sum"))]


class LawStruct(ctypes.Structure):
    """``ecu_law``."""
    _fields_ = [("kind", _c_int32), ("continuous", _c_int32), ("has_fixed_current", _c_int32),
                ("pad", _c_int32),
                *((n, _c_double) for n in ("c_min", "c_max", "ks", "c", "gain", "weight",
                                            "alpha2", "fixed_current"))]


class MrStruct(ctypes.Structure):
    """``ecu_mr_model``."""
    _fields_ = [("coef", ((_c_double * 8) * 3) * 2), ("i_max", _c_double),
                ("has_v_range", _c_int32), ("pad", _c_int32), ("v_lo", _c_double),
                ("v_hi", _c_double)]


class EcuCoreStruct(ctypes.Structure):
    """``ecu_core``."""
    _fields_ = [("est", EstimatorStruct), ("law", LawStruct), ("has_mr", _c_int32),
                ("ideal", _c_int32), ("mr", MrStruct)]


#: The ObserverState fields the struct holds as they are (``started`` and ``offset`` are
#: coded: an int, and has_offset for None).
_STATE = ("elapsed", "x", "v", "b", "p", "w", "a_rel", "a_body", "cal_sum", "cal_n")
#: The C struct of each ctypes structure (ecu_core.c: ecu_core_layout checks them).
_STRUCTS = {"ecu_estimator": EstimatorStruct, "ecu_law": LawStruct, "ecu_mr_model": MrStruct,
            "ecu_core": EcuCoreStruct}


def _continuous(law: laws.ControlLaw) -> dict:
    return {"continuous": int(law.mode == "continuous")}


#: Law class -> (its C kind, ecu_core.h's enum, the struct fields of its options).
_LAWS: dict[type, tuple[str, Callable[[laws.ControlLaw], dict]]] = {
    laws.PassiveLaw: ("LAW_PASSIVE", lambda law: {"c": law.c}),
    laws.SkyhookLaw: ("LAW_SKYHOOK", lambda law: {**_continuous(law), "gain": law.c_sky}),
    laws.GroundhookLaw: ("LAW_GROUNDHOOK",
                         lambda law: {**_continuous(law), "gain": law.c_gnd}),
    laws.HybridLaw: ("LAW_HYBRID", lambda law: {**_continuous(law), "gain": law.gain,
                                                "weight": law.weight}),
    laws.AddLaw: ("LAW_ADD", lambda law: {}),
    laws.ShAddLaw: ("LAW_SH_ADD", lambda law: {"alpha2": law.alpha2}),
    laws.WeakVoltageLaw: ("LAW_WV", lambda law: {}),
    laws.WeakCurrentLaw: ("LAW_WC", lambda law: {}),
    laws.MixedLaw: ("LAW_MIXED", lambda law: {}),
}


def compiled_form(core: EcuCore) -> str | None:
    """None when ``core`` has a compiled form, else why not (one line)."""
    if type(core.estimator) not in (ComplementaryEstimator, IdealEstimator):
        return f"the {core.estimator.kind} estimator has no compiled form"
    if type(core.law) not in _LAWS:
        return f"the law {core.law.name!r} has no compiled form"
    if core.inverse_model is not None and type(core.inverse_model) is not MRInverseModel:
        return "the inverse model has no compiled form"
    return None


def _law_struct(law: laws.ControlLaw) -> LawStruct:
    kind, options = _LAWS[type(law)]
    fixed = law.fixed_current
    return LawStruct(kind=layout()[kind], c_min=law.params.c_min, c_max=law.params.c_max,
                     ks=law.params.ks,
                     has_fixed_current=int(fixed is not None),
                     fixed_current=0.0 if fixed is None else fixed, **options(law))


def _mr_struct(model: MRInverseModel) -> MrStruct:
    mr = MrStruct(i_max=model.i_max, has_v_range=int(model.v_range is not None))
    if model.v_range is not None:
        mr.v_lo, mr.v_hi = model.v_range
    for j, loop in enumerate((model.upper, model.lower)):
        for r, row in enumerate((loop.b, loop.c, loop.d)):
            mr.coef[j][r][:] = row
    return mr


_library: ctypes.CDLL | None = None
_layout: dict[str, int] = {}


def check_library(lib: ctypes.CDLL) -> dict[str, int]:
    """The layout table of a library holding ecu_core.c, checked against the ctypes
    structures and the measurement (raises native_lib.NativeLayoutError)."""
    table = read_layout(lib, "ecu_core_layout")
    order = {f"ECU_{n.upper()}": i for i, n in enumerate(MEASUREMENT_IDEAL)}
    place = Command(*range(_N_CMD))  # each field holds its place in the command
    order |= {"CMD_CURRENT": place.current, "CMD_C_DEMAND": place.c_demand,
              "CMD_FORCE": place.force_demand}
    check_layout(table, _STRUCTS, {"ECU_N_MEAS": len(MEASUREMENT),
                                   "ECU_N_MEAS_IDEAL": len(MEASUREMENT_IDEAL),
                                   "ECU_N_CMD": _N_CMD, **order})
    return table


def layout() -> dict[str, int]:
    """The compiled core's struct sizes, field offsets and enum values by name."""
    library()
    return _layout


def library() -> ctypes.CDLL:
    """The compiled core, built on first use and checked (raises
    native_lib.NativeBuildError, or native_lib.NativeLayoutError for a ctypes structure
    that is not the C one)."""
    global _library
    if _library is None:
        lib = load_library("ecu_core", SOURCES, (C_DIR,))
        _layout.update(check_library(lib))
        lib.ecu_core_step.argtypes = [ctypes.POINTER(EcuCoreStruct),
                                      ctypes.POINTER(_c_double), _c_double,
                                      ctypes.POINTER(_c_double)]
        lib.ecu_core_step.restype = None
        _library = lib
    return _library


class CompiledCore:
    """The compiled form of ``core`` (check :func:`compiled_form` first), its estimator
    state copied from ``core`` as it is now."""

    def __init__(self, core: EcuCore):
        why = compiled_form(core)
        if why is not None:
            raise ValueError(why)
        est = core.estimator
        self.core = core
        self.ideal = type(est) is IdealEstimator
        #: the measurement :meth:`step` takes, in its order
        self.names = MEASUREMENT_IDEAL if self.ideal else MEASUREMENT
        self.struct = EcuCoreStruct(law=_law_struct(core.law), ideal=int(self.ideal),
                                    has_mr=int(core.inverse_model is not None))
        if not self.ideal:
            self.struct.est = EstimatorStruct(**dataclasses.asdict(est.params()))
        if core.inverse_model is not None:
            self.struct.mr = _mr_struct(core.inverse_model)
        self.load_state()
        self._meas = (_c_double * len(self.names))()
        self._cmd = (_c_double * _N_CMD)()

    def load_state(self) -> None:
        """Copy the Python estimator's state into the compiled one (the ideal one has none)."""
        if self.ideal:
            return
        state, s = self.core.estimator.state(), self.struct.est
        for field in _STATE:
            setattr(s, field, getattr(state, field))
        s.started = int(state.started)
        s.has_offset = int(state.offset is not None)
        s.offset = 0.0 if state.offset is None else state.offset

    def store_state(self) -> None:
        """Copy the compiled estimator's state back into the Python core."""
        if self.ideal:
            return
        s = self.struct.est
        self.core.estimator.load_state(ObserverState(
            started=bool(s.started), offset=s.offset if s.has_offset else None,
            **{field: getattr(s, field) for field in _STATE}))

    def step(self, measurement: Sequence[float], dt: float) -> Command:
        """One tick: ``measurement`` in the order of :attr:`names` (m/s2, m/s2, m, then m/s
        for an ideal core), dt [s]; finite values only (the caller checks)."""
        self._meas[:] = measurement
        library().ecu_core_step(ctypes.byref(self.struct), self._meas, dt, self._cmd)
        return Command(*self._cmd)

