"""The offline loop compiled (``hil/loop/c/closed_loop.c``): the ticks of
:class:`hil.loop.tick.PlantLoop` with the in-process ECU, in C, the same rows bit for bit.

It runs where it gives exactly what the Python loop gives: one FMI 2.0 or 3.0 co-simulation
plant with its binding (a mapping's names and units, the roles it lacks), any sensor model
(:mod:`hil.sensors.compiled`), and either a constant command (the passive baseline) or the
in-process ECU with its timing (a compute delay, an own period), its core one that
:mod:`ecu.compiled` covers. Elsewhere :func:`why_python` says why the Python loop runs.
The run goes block by block (Ctrl-C is seen between blocks); an FMI error, a stop of the FMU
or a diverging output ends it with the error the Python tick raises, after the same rows.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np
from fmpy.fmi1 import FMICallException

from can_protocol.signals import SENSOR_SIGNALS, TRUE_VEL_SIGNALS
from ecu import compiled as ecu_compiled
from hil.ecu_link.command import ActuatorCommand
from hil.ecu_link.in_process import APPLIED_SIGNALS, ConstantLink, InProcessLink, LinkState
from hil.errors import FmuError
from hil.loop.tick import PlantLoop
from hil.plant.binding import DRIVEN_INPUTS, OUTPUT_ROLES, REQUIRED_OUTPUTS
from hil.plant.fmu import FmuPlant, check_finite, fmi3_step_end
from hil.sensors import compiled as sensors_compiled
from hil.sensors.channel import SensorChannel
from hil.sensors.compiled import CompiledSensor, SensorStruct
from native_lib import NativeBuildError, check_layout, load_library, read_layout

__all__ = ["BLOCK_TICKS", "CompiledLoop", "check_library", "compiled_loop", "library",
           "why_python"]

SOURCE = Path(__file__).resolve().parent / "c" / "closed_loop.c"
#: Ticks per call into C (a Ctrl-C waits for at most one block).
BLOCK_TICKS = 8192
_N_OUT_MAX = 16
#: What the ECU reads at most (closed_loop.c: ECU_N_MEAS_IDEAL): three sensed signals and,
#: for the ideal estimator, the three true velocities; the command's signals follow them in
#: the saturation counts.
_N_READ = 6
#: The FMI functions the loop calls, by FMI version (closed_loop.c: STOP_SET_REAL ...).
_CALLS = {2: ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal"),
          3: ("fmi3SetFloat64", "fmi3DoStep", "fmi3GetFloat64")}
_d, _i32, _i64, _u32, _p = (ctypes.c_double, ctypes.c_int32, ctypes.c_int64, ctypes.c_uint,
                            ctypes.c_void_p)


class _Signal(ctypes.Structure):
    _fields_ = [("scale", _d), ("offset", _d), ("raw_min", _d), ("raw_max", _d),
                ("integer", _i32), ("pad", _i32)]


class _Loop(ctypes.Structure):
    _fields_ = [("component", _p), ("set_real", _p), ("do_step", _p), ("get_real", _p),
                ("fmi_version", _i32), ("pad", _i32), ("vr_in", _u32 * 4),
                ("vr_out", _u32 * _N_OUT_MAX), ("n_in", _i32), ("n_out", _i32),
                ("n_roles", _i32), ("n_meas", _i32), ("in_slot", _i32 * 4),
                ("role_slot", _i32 * _N_OUT_MAX), ("identity", _i32), ("with_rate", _i32),
                ("in_scale", _d * 4), ("in_offset", _d * 4), ("out_scale", _d * _N_OUT_MAX),
                ("out_offset", _d * _N_OUT_MAX), ("meas_slot", _i32 * _N_READ),
                ("with_ecu", _i32), ("with_scaling", _i32), ("sensor", SensorStruct * 3),
                ("frame", _Signal * _N_READ), ("command", _Signal * 2),
                ("h", _d), ("limit", _d * _N_READ)]


class _Command(ctypes.Structure):
    _fields_ = [("current", _d), ("c_demand", _d), ("age_s", _d), ("failsafe", _d)]


_QUEUE = 64  # closed_loop.c: HIL_QUEUE


class _Timing(ctypes.Structure):
    _fields_ = [("own_period", _i32), ("has_latest", _i32), ("standstill", _i32),
                ("pad", _i32), ("compute_delay", _d),
                ("period", _d), ("origin", _d), ("j", _i64), ("latest", _d * _N_READ),
                ("head", _i32), ("count", _i32), ("release", _d * _QUEUE),
                ("queued", _Command * _QUEUE), ("applied", _Command), ("last_valid", _d),
                ("accepted", _d * _N_READ), ("has_accepted", _i32), ("pad2", _i32)]


class _Stop(ctypes.Structure):
    _fields_ = [("call", _i32), ("status", _i32), ("done", _i64), ("last_time", _d),
                ("y", _d * _N_OUT_MAX), ("saturated", _i64 * (_N_READ + 2)),
                ("meas", _d * _N_READ)]


_library: ctypes.CDLL | None = None
#: The C struct of each ctypes structure (closed_loop.c: hil_loop_layout checks them).
_STRUCTS = {"hil_signal": _Signal, "hil_loop": _Loop, "hil_command": _Command,
            "hil_timing": _Timing, "hil_loop_stop": _Stop}
#: closed_loop.c's enum values (the stop codes: STOP_DO_STEP ...), from the library.
_C: dict[str, int] = {}


def check_library(lib: ctypes.CDLL) -> dict[str, int]:
    """The layout table of the closed loop's library, checked against every ctypes
    structure the loop hands it (the core's and the sensors' too) and the sizes it is
    written with (raises native_lib.NativeLayoutError)."""
    ecu_compiled.check_library(lib)
    sensors_compiled.check_library(lib)
    table = read_layout(lib, "hil_loop_layout")
    check_layout(table, _STRUCTS, {"HIL_N_IN": len(DRIVEN_INPUTS), "HIL_MAX_OUT": _N_OUT_MAX,
                                   "HIL_QUEUE": _QUEUE})
    return table


def library() -> ctypes.CDLL:
    """The closed loop compiled (with the core and the sensors), built on first use and
    checked (raises native_lib.NativeBuildError, or native_lib.NativeLayoutError)."""
    global _library
    if _library is None:
        lib = load_library("hil_closed_loop",
                           (SOURCE, *ecu_compiled.SOURCES, *sensors_compiled.SOURCES),
                           (ecu_compiled.C_DIR, sensors_compiled.C_DIR))
        _C.update(check_library(lib))
        lib.hil_run_ticks.argtypes = [ctypes.POINTER(_Loop),
                                      ctypes.POINTER(ecu_compiled.EcuCoreStruct),
                                      ctypes.POINTER(_d), _i64, _i64, ctypes.POINTER(_d),
                                      ctypes.POINTER(_Timing), ctypes.POINTER(_Stop)]
        lib.hil_run_ticks.restype = _i64
        lib.hil_standstill.argtypes = [ctypes.POINTER(_Loop),
                                       ctypes.POINTER(ecu_compiled.EcuCoreStruct),
                                       ctypes.POINTER(_Timing), ctypes.POINTER(_d),
                                       ctypes.POINTER(_d), ctypes.POINTER(_d), _i64,
                                       ctypes.POINTER(_Stop)]
        lib.hil_standstill.restype = _i32
        _library = lib
    return _library


def _why_not_link(link: object) -> str | None:
    if isinstance(link, ConstantLink):
        return None
    if type(link) is not InProcessLink:
        return f"the link {type(link).__name__} has no compiled form"
    timing = link.timing
    if timing.compute_delay / min(link.dt, timing.period or link.dt) > _QUEUE - 8:
        return "the ECU's compute delay holds more commands than the compiled queue"
    if link.scaling is not None and any(
            _codec_names(link.scaling.codec, frame) != names for frame, names in
            _frames_read(link.ideal_sensors)):
        return "the DBC's Sensors frames are not the ECU's measurement"
    return ecu_compiled.compiled_form(link.core)


def _frames_read(ideal: bool) -> list[tuple[str, tuple[str, ...]]]:
    """The frames the ECU reads and their signals, in the compiled core's order."""
    frames = [("Sensors", SENSOR_SIGNALS)]
    return frames + [("SensorsTrueVel", TRUE_VEL_SIGNALS)] if ideal else frames


def _codec_names(codec: object, frame: str) -> tuple[str, ...]:
    """The data signals of ``frame`` in the DBC, in their order."""
    return tuple(codec.layout(frame).signal_names)


def why_python(loop: PlantLoop, link: object) -> str | None:
    """None when :class:`CompiledLoop` can run ``loop`` with ``link``, else why not."""
    if type(loop.plant) is not FmuPlant:  # model exchange, a system of FMUs
        return f"the plant is a {type(loop.plant).__name__}, not one co-simulation FMU"
    if loop.plant.fmi_version not in _CALLS:
        return f"the plant is an FMI {loop.plant.fmi_version} FMU"
    if loop.sensors is not None and any(type(c) is not SensorChannel
                                        for c in loop.sensors.channels.values()):
        return "a sensor has no compiled form"
    return _why_not_link(link)


def _signal(codec: object, frame: str, name: str) -> _Signal:
    sig = next(s for s in codec.layout(frame).signals if s.name == name)
    return _Signal(sig.scale, sig.offset, float(sig.raw_min), float(sig.raw_max),
                   int(sig.integer))


def _function(handle: object, name: str) -> int:
    return ctypes.cast(getattr(handle.dll, name), _p).value


class CompiledLoop:
    """``loop`` with ``link`` stepped in C, made right after ``link.start``: the rest of the
    standstill (:meth:`standstill`), then the ticks (:meth:`run`); check :func:`why_python`
    first. The state of the core, the link's timing and the sensors goes in and back, the
    frames' saturations are added to the codec's."""

    def __init__(self, loop: PlantLoop, link: InProcessLink | ConstantLink):
        self.loop, self.link = loop, link
        plant, handle = loop.plant, loop.plant.handle
        component = handle.component
        set_real, do_step, get_real = (_function(handle, f) for f in _CALLS[plant.fmi_version])
        self.struct = _Loop(component=getattr(component, "value", component),
                            set_real=set_real, do_step=do_step, get_real=get_real,
                            fmi_version=plant.fmi_version, h=loop.h)
        self._binding_in(loop)
        names = loop.output_names
        self.struct.meas_slot[:3] = [names.index(n) for n in ecu_compiled.MEASUREMENT]
        self.core = None
        self._read: list[tuple[str, str]] = []  # (frame, signal) the ECU reads, in order
        if isinstance(link, InProcessLink):
            self.core = ecu_compiled.CompiledCore(link.core)
            self._read = [(f, n) for f, sigs in _frames_read(self.core.ideal) for n in sigs]
            self.struct.with_ecu, self.struct.n_meas = 1, len(self._read)
            self.struct.meas_slot[: len(self._read)] = [names.index(n) for _, n in self._read]
            limits = link.params().limits
            self.struct.limit[: len(self._read)] = [limits[n] for _, n in self._read]
            self._scaling_in(link)
        self.timing = _Timing(applied=_Command(*_as_tuple(link.state().applied)))
        if self.core is not None:
            self._timing_in(link)
        self.stop = _Stop()
        #: where the Python ticks took over: the ECU refused a sample (None: C throughout)
        self.python_from: str | None = None

    def _binding_in(self, loop: PlantLoop) -> None:
        """The plant's variables, the roles they play and their units (PlantLoop's)."""
        s, plant = self.struct, loop.plant
        n_in, n_out = len(loop.input_variables), len(loop.output_variables)
        s.n_in, s.n_out, s.n_roles = n_in, n_out, len(OUTPUT_ROLES)
        s.vr_in[:n_in] = [plant.variable(n).value_reference for n in loop.input_variables]
        s.vr_out[:n_out] = [plant.variable(n).value_reference for n in loop.output_variables]
        tick = loop.params()
        s.in_slot[:n_in] = tick.in_slots
        s.in_scale[:n_in] = [c[0] for c in tick.in_conv]
        s.in_offset[:n_in] = [c[1] for c in tick.in_conv]
        s.out_scale[:n_out] = [c[0] for c in tick.out_conv]
        s.out_offset[:n_out] = [c[1] for c in tick.out_conv]
        s.role_slot[: len(OUTPUT_ROLES)] = tick.role_slots
        s.identity, s.with_rate = int(tick.identity), int(tick.with_rate)

    def _timing_in(self, link: InProcessLink) -> None:
        """The link's timing, its pending commands and its newest sample into C."""
        t, params, state = self.timing, link.params(), link.state()
        t.compute_delay = params.compute_delay
        t.last_valid = state.last_valid
        if state.last_vel is not None:  # only the true velocities of it are used
            t.has_accepted = 1
            t.accepted[: len(self._read)] = [state.last_vel.get(n, 0.0) for _, n in self._read]
        if params.tasks is not None:
            t.own_period, (t.period, t.origin), t.j = 1, params.tasks, state.next_task
        if state.latest is not None:
            t.has_latest = 1
            t.latest[: len(self._read)] = [state.latest[n] for _, n in self._read]
        # the first standstill sample's answer
        for i, (release, cmd) in enumerate(state.pending):
            t.release[i], t.queued[i] = release, _Command(*_as_tuple(cmd))
        t.count = len(state.pending)

    def _timing_out(self, link: InProcessLink) -> None:
        """The command applied, the pending ones and the task clock back into the link."""
        t = self.timing
        slots = [(t.head + i) % _QUEUE for i in range(t.count)]
        link.load_state(LinkState(
            applied=_command(t.applied),
            pending=[(t.release[j], _command(t.queued[j])) for j in slots],
            next_task=int(t.j) if t.own_period else None,
            latest={n: t.latest[i] for i, (_, n) in enumerate(self._read)} if t.has_latest
            else None,
            last_valid=t.last_valid,
            last_vel={n: t.accepted[i] for i, (_, n) in enumerate(self._read)
                      if n in TRUE_VEL_SIGNALS} if t.has_accepted and link.ideal_sensors else None))

    def _scaling_in(self, link: InProcessLink) -> None:
        if link.scaling is None:
            return
        codec = link.scaling.codec
        self.struct.with_scaling = 1
        for i, (frame, name) in enumerate(self._read):
            self.struct.frame[i] = _signal(codec, frame, name)
        for i, name in enumerate(_COMMAND_SIGNALS):
            self.struct.command[i] = _signal(codec, "CurrentCommand", name)

    def standstill(self, readings: list[tuple[float, dict[str, float]]]) -> None:
        """The readings of the car at rest after the first (``PlantLoop.start_readings``:
        time [s], what the sensors measure) sent to the ECU in C, as ``link.send`` would."""
        if self.core is None or not readings:
            return
        names = self.loop.output_names
        times = np.array([t for t, _ in readings], dtype=np.float64)
        measured = np.array([[r[n] for n in ecu_compiled.MEASUREMENT] for _, r in readings],
                            dtype=np.float64)
        outputs = np.array([[r[n] for n in names] for _, r in readings], dtype=np.float64)
        as_p = ctypes.POINTER(_d)
        try:
            call = library().hil_standstill(
                ctypes.byref(self.struct), ctypes.byref(self.core.struct),
                ctypes.byref(self.timing), measured.ctypes.data_as(as_p),
                outputs.ctypes.data_as(as_p), times.ctypes.data_as(as_p), len(readings),
                ctypes.byref(self.stop))
        finally:
            self._hand_back()
        if call == _C["STOP_IMPLAUSIBLE"]:  # the ECU refuses a sample: the rest as send does
            i = int(self.stop.done)
            self.link.take(self._refused(), float(times[i]))
            for t, reading in readings[i + 1:]:
                self.link.send(reading, t)
            self.python_from = f"the standstill's sample at t = {times[i]:g} s"
        elif call:
            raise RuntimeError("the compiled loop's command queue overflowed before tick 0")

    def _refused(self) -> dict[str, float]:
        """The sample the ECU refused, as it read it (C's ``stop.meas``)."""
        return {n: float(self.stop.meas[i]) for i, (_, n) in enumerate(self._read)}

    def road(self, n_ticks: int) -> np.ndarray:
        """Road heights [m] at the start of ticks 0 .. n_ticks, as the Python tick asks."""
        height, h = self.loop.road_height, self.loop.h
        return np.array([height(k * h) for k in range(n_ticks + 1)], dtype=np.float64)

    def run(self, n_ticks: int) -> None:
        """Ticks 0 .. n_ticks - 1 into the loop's recorder; raises what the Python tick
        raises (FmuError, PlantStopped, PlantDiverged) after the rows before it."""
        recorder, loop = self.loop.recorder, self.loop
        if recorder.data.shape[1] != 6 + len(OUTPUT_ROLES) + len(REQUIRED_OUTPUTS):
            raise ValueError("the recorder's channels are not the tick's row")
        if self.python_from is not None:  # the link's watchdog may hold the failsafe now
            self._python_ticks(0, n_ticks)
            return
        road = self.road(n_ticks)
        front_end = self.loop.sensors
        sensors = [CompiledSensor(front_end.channels.get(name) if front_end else None,
                                  n_ticks, self.struct.sensor[i])
                   for i, name in enumerate(ecu_compiled.MEASUREMENT)]
        core = ctypes.byref(self.core.struct) if self.core else None
        first_row, self.stop.done = recorder.rows, 0
        try:
            for k0 in range(0, n_ticks, BLOCK_TICKS):
                k1 = min(n_ticks, k0 + BLOCK_TICKS)
                rows = recorder.data[first_row + k0: first_row + k1]
                library().hil_run_ticks(
                    ctypes.byref(self.struct), core, road.ctypes.data_as(ctypes.POINTER(_d)),
                    k0, k1, rows.ctypes.data_as(ctypes.POINTER(_d)), ctypes.byref(self.timing),
                    ctypes.byref(self.stop))
                if self.stop.call:
                    break
        finally:  # the rows C wrote are kept, whatever ended the run (Ctrl-C included)
            recorder.rows = first_row + self.stop.done
            if self.stop.done:
                loop.last_t = self.stop.done * loop.h
            for sensor in sensors:
                sensor.hand_back()
            self._hand_back()
        if self.stop.call == _C["STOP_IMPLAUSIBLE"]:
            k = int(self.stop.done)  # tick k - 1 is done but for the ECU's part
            self.link.take(self._refused(), k * loop.h)
            self.python_from = f"tick {k - 1}"
            self._python_ticks(k, n_ticks)
        elif self.stop.call:
            self._raise(self.stop.done)

    def _python_ticks(self, k0: int, n_ticks: int) -> None:
        """Ticks k0 .. n_ticks - 1 in Python (after the ECU refused a sample: its refusals
        and the bench's watchdog are the link's, in Python)."""
        for k in range(k0, n_ticks):
            self.loop.tick(k)

    def _raise(self, k: int) -> None:
        """The error the Python tick raises where the C loop stopped, at tick ``k``."""
        plant, call = self.loop.plant, self.stop.call
        if call == _C["STOP_QUEUE_FULL"]:  # why_python keeps such runs in Python
            raise RuntimeError(f"the compiled loop's command queue overflowed at tick {k}")
        terminate, early = call == _C["STOP_TERMINATE"], call == _C["STOP_EARLY_RETURN"]
        if terminate or early:
            raise fmi3_step_end(terminate, early, self.stop.last_time)
        if call != _C["STOP_NOT_FINITE"]:
            fmi_call = (_C["STOP_SET_REAL"], _C["STOP_DO_STEP"], _C["STOP_GET_REAL"]).index(call)
            exc = FMICallException(_CALLS[plant.fmi_version][fmi_call], self.stop.status)
            raise (plant.step_error(exc) if call == _C["STOP_DO_STEP"]
                   else plant.error(exc)) from exc
        n = self.struct.n_out
        check_finite(self.loop.output_names, list(self.stop.y[:n]), (k + 1) * self.loop.h)
        raise FmuError(f"the compiled loop stopped at tick {k} on finite outputs")

    def _hand_back(self) -> None:
        """The estimator's state and the link's timing back into Python; the saturations
        counted."""
        if self.core is None:
            return
        self.core.store_state()
        self._timing_out(self.link)
        if self.link.scaling is not None:
            saturated = self.link.scaling.codec.saturated
            counts = list(self.stop.saturated)  # the frame signals read, then the command
            keys = [(f"{frame}.{name}", counts[i]) for i, (frame, name) in enumerate(self._read)]
            keys += [(f"CurrentCommand.{n}", counts[_N_READ + i])
                     for i, n in enumerate(_COMMAND_SIGNALS)]
            for key, count in keys:
                if count:
                    saturated[key] = saturated.get(key, 0) + int(count)
            self.stop.saturated[:] = [0] * len(counts)


#: The CurrentCommand signals the plant applies, in the order of the C command.
_COMMAND_SIGNALS = ("current", "c_demand")
# What the C side is written for (plain exceptions: ``python -O`` keeps them).
if set(_COMMAND_SIGNALS) != APPLIED_SIGNALS:
    raise ImportError("the compiled loop's command signals are not those the plant applies")
if tuple(REQUIRED_OUTPUTS) != tuple(ecu_compiled.MEASUREMENT):  # the C row's order
    raise ImportError("the compiled loop's measured channels are not the ECU's measurement")
if len(OUTPUT_ROLES) > _N_OUT_MAX or len(ecu_compiled.MEASUREMENT_IDEAL) != _N_READ:
    raise ImportError("the compiled loop's arrays do not fit the plant's outputs")


def _as_tuple(cmd: ActuatorCommand) -> tuple[float, float, float, float]:
    return (cmd.current, cmd.c_demand, cmd.age_s, 1.0 if cmd.failsafe else 0.0)


def _command(c: _Command) -> ActuatorCommand:
    return ActuatorCommand(c.current, c.c_demand, c.age_s, c.failsafe != 0.0)


def compiled_loop(loop: PlantLoop, link: object, wanted: str) -> tuple[CompiledLoop | None, str]:
    """The compiled loop of ``loop`` (None: the Python loop runs) and what ran, for the
    summary: ``wanted`` is the run's ``offline_loop`` ('auto' or 'python')."""
    if wanted == "python":
        return None, "python (asked for)"
    why = why_python(loop, link)
    if why is None:
        try:
            library()
            return CompiledLoop(loop, link), "compiled"
        except NativeBuildError as exc:
            why = str(exc)
    return None, f"python ({why})"
