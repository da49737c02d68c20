"""One tick of the bench, the same in real time and offline.

Tick k (t = k h): take the newest command (sample and hold), set the FMU inputs (road height
at t and its slope to t + h, current, damping), doStep(t, h), read the outputs at t + h, pass
them through the sensors (:mod:`hil.sensors`), send what they measure to the ECU, record the
row. The command that tick k applies was computed from the outputs of tick k-1.
Writing the records to disk is not the tick's: the real-time loop flushes them in its idle
time (:class:`hil.loop.idle.IdleWriter`), the offline loop at the end.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

from hil.ecu_link.command import EcuLink
from hil.errors import ConfigError
from hil.plant.binding import DRIVEN_INPUTS, OUTPUT_ROLES, REQUIRED_OUTPUTS, Binding
from hil.plant.fmu import FmuPlant, check_finite
from hil.record.channels import ChannelRecorder
from hil.sensors import SensorFrontEnd

COMMAND_CHANNELS = (("current", "A"), ("c_demand", "N.s/m"), ("cmd_age", "s"), ("failsafe", "1"))
#: What the sensors measured (before the frame's scaling), one channel per sensor signal.
MEASURED_CHANNELS = tuple((f"{n}_meas", OUTPUT_ROLES[n]) for n in REQUIRED_OUTPUTS)


def channel_layout() -> tuple[list[str], list[str]]:
    """Names and units of the recorded channels, in row order."""
    pairs = [("t", "s"), ("zr", "m"), *OUTPUT_ROLES.items(), *COMMAND_CHANNELS,
             *MEASURED_CHANNELS]
    return [p[0] for p in pairs], [p[1] for p in pairs]


@dataclasses.dataclass(frozen=True)
class TickParams:
    """How a tick drives and reads the plant (a compiled twin is built from it): for each
    input the plant takes, its place in DRIVEN_INPUTS and its (scale, offset) (bench =
    scale * fmu + offset); each output's (scale, offset); for each of OUTPUT_ROLES its place
    in the outputs (-1: the plant has none); no conversion at all; the plant takes the
    road's rate zr_rate."""

    in_slots: tuple[int, ...]
    in_conv: tuple[tuple[float, float], ...]
    out_conv: tuple[tuple[float, float], ...]
    role_slots: tuple[int, ...]
    identity: bool
    with_rate: bool


class PlantLoop:
    """The per-tick work: plant, link and recorder, for a step ``h`` [s]."""

    def __init__(self, plant: FmuPlant, road_height: Callable[[float], float], link: EcuLink,
                 recorder: ChannelRecorder, h: float, binding: Binding | None = None,
                 needs: frozenset[str] = frozenset(), sensors: SensorFrontEnd | None = None):
        binding = binding or Binding.by_name(set(plant.variables))
        missing = binding.missing_outputs(set(REQUIRED_OUTPUTS) | set(needs))
        if missing:
            raise ConfigError(f"the plant binds no {', '.join(missing)}; map them in the "
                              "mapping file's [outputs] (see docs/third-party-fmu.md)")
        self.plant = plant
        self.road_height = road_height
        self.link = link
        self.recorder = recorder
        self.h = h
        self._in_roles = [r for r in DRIVEN_INPUTS if r in binding.inputs]
        self._in_slots = [DRIVEN_INPUTS.index(r) for r in self._in_roles]
        self._in_conv = [(binding.inputs[r].scale, binding.inputs[r].offset)
                         for r in self._in_roles]
        #: the FMU variables of the driven inputs and of the outputs, in the tick's order
        self.input_variables = [binding.inputs[r].name for r in self._in_roles]
        self._write = plant.real_writer(self.input_variables)
        self.output_names = [r for r in OUTPUT_ROLES if r in binding.outputs]
        self._out_conv = [(binding.outputs[r].scale, binding.outputs[r].offset)
                          for r in self.output_names]
        self._identity = all(c == (1.0, 0.0) for c in self._in_conv + self._out_conv)
        self._all_driven = self._identity and self._in_roles == list(DRIVEN_INPUTS)
        self.output_variables = [binding.outputs[r].name for r in self.output_names]
        self._read_raw = plant.real_reader(self.output_variables)
        self._slots = [self.output_names.index(r) if r in binding.outputs else -1
                       for r in OUTPUT_ROLES]
        self._every_output = self._slots == list(range(len(OUTPUT_ROLES)))  # y is the row
        self.sensors = sensors
        self._with_rate = "zr_rate" in self._in_roles  # else the road is held over the step
        self._zr_next = (-1, 0.0)  # (tick, road height at its start) computed one tick ahead
        self.last_t = 0.0

    def params(self) -> TickParams:
        """The plant's binding as the tick uses it (see :class:`TickParams`)."""
        return TickParams(tuple(self._in_slots), tuple(self._in_conv), tuple(self._out_conv),
                          tuple(self._slots), self._identity, self._with_rate)

    def _read(self) -> list[float]:
        y = self._read_raw()
        if self._identity:
            return y
        return [s * v + o for v, (s, o) in zip(y, self._out_conv, strict=True)]

    def initial_outputs(self) -> dict[str, float]:
        """What the sensors measure at the start (the plant at rest for a zero road): the
        values a link is started with."""
        outputs = dict(zip(self.output_names, self._read(), strict=True))
        return outputs if self.sensors is None else self.sensors.measure(outputs, 0.0)

    def start_readings(self, standstill_s: float) -> list[tuple[float, dict[str, float]]]:
        """(time [s], what the sensors measure) of the car at rest before it moves: one per
        tick from -standstill_s, the last at 0 (:meth:`initial_outputs`). The ECU calibrates
        its sensors on them (docs/sensors.md); a link is started with the first."""
        n = int(round(standstill_s / self.h))
        outputs = dict(zip(self.output_names, self._read(), strict=True))
        measure = self.sensors.measure if self.sensors is not None else (lambda o, _t: o)
        return [((j - n) * self.h, measure(outputs, (j - n) * self.h)) for j in range(n + 1)]

    def _road(self, k: int) -> float:
        """Road height at the start of tick ``k`` [m] (each computed once)."""
        done_k, zr = self._zr_next
        return zr if done_k == k else self.road_height(k * self.h)

    def tick(self, k: int) -> None:
        """Run tick ``k``; raises PlantStopped/PlantDiverged/FmuError from the plant."""
        h = self.h
        t = k * h
        cmd = self.link.command(t)
        zr = self._road(k)
        zr_end, zr_rate = zr, 0.0
        if self._with_rate:
            zr_end = self.road_height((k + 1) * h)
            self._zr_next = (k + 1, zr_end)
            zr_rate = (zr_end - zr) / h
        driven = (zr, zr_rate, cmd.current, cmd.c_demand)  # in the order of DRIVEN_INPUTS
        if self._all_driven:
            self._write(driven)
        elif self._identity:
            self._write([driven[i] for i in self._in_slots])
        else:
            self._write([(driven[i] - o) / s
                         for i, (s, o) in zip(self._in_slots, self._in_conv, strict=True)])
        self.plant.do_step(t, h)
        y = self._read()
        t_next = (k + 1) * h
        if not math.isfinite(sum(y)):
            check_finite(self.output_names, y, t_next)
        outputs = dict(zip(self.output_names, y, strict=True))
        measured = outputs if self.sensors is None else self.sensors.measure(outputs, t_next)
        self.link.send(measured, t_next)
        nan = math.nan
        row = y if self._every_output else [y[i] if i >= 0 else nan for i in self._slots]
        self.recorder.record((t_next, zr_end, *row, cmd.current, cmd.c_demand, cmd.age_s,
                              1.0 if cmd.failsafe else 0.0,
                              *(measured[n] for n in REQUIRED_OUTPUTS)))
        self.last_t = t_next
