"""One tick of the bench, the same in real time and offline.

Tick k (t = k h): take the newest command (sample and hold), set the FMU inputs (road height
at t, current, damping), doStep(t, h), read the outputs at t + h, send them to the ECU,
record the row. The command that tick k applies was computed from the outputs of tick k-1.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from hil.fmu_plant import FmuPlant, check_finite
from hil.links import Applied, EcuLink
from hil.recording import ChannelRecorder

PLANT_OUTPUTS: tuple[tuple[str, str], ...] = (
    ("body_acc", "m/s2"), ("wheel_acc", "m/s2"), ("susp_defl", "m"), ("body_vel", "m/s"),
    ("wheel_vel", "m/s"), ("defl_vel", "m/s"), ("tire_load", "N"), ("damper_force", "N"),
    ("body_pos", "m"), ("wheel_pos", "m"),
)
PLANT_INPUTS = ("zr", "current", "c_cmd")
COMMAND_CHANNELS = (("current", "A"), ("c_demand", "N.s/m"), ("cmd_age", "s"), ("failsafe", "1"))


def channel_layout() -> tuple[list[str], list[str]]:
    """Names and units of the recorded channels, in row order."""
    pairs = [("t", "s"), ("zr", "m"), *PLANT_OUTPUTS, *COMMAND_CHANNELS]
    return [p[0] for p in pairs], [p[1] for p in pairs]


class ConstantLink:
    """A link that always applies the same command (the passive baseline needs no ECU)."""

    def __init__(self, command: Applied):
        self._cmd = command

    def start(self, outputs: dict, t: float) -> None:
        pass

    def command(self, t: float) -> Applied:
        return self._cmd

    def send(self, outputs: dict, t: float) -> None:
        pass

    def close(self) -> None:
        pass


class PlantLoop:
    """The per-tick work: plant, link and recorder, for a step ``h`` [s]."""

    def __init__(self, plant: FmuPlant, road_height: Callable[[float], float], link: EcuLink,
                 recorder: ChannelRecorder, h: float, flush_every: int,
                 on_flush: Callable[[], None] | None = None):
        self.plant = plant
        self.road_height = road_height
        self.link = link
        self.recorder = recorder
        self.h = h
        self.flush_every = max(1, flush_every)
        self.on_flush = on_flush
        self.output_names = [n for n, _ in PLANT_OUTPUTS]
        self._write = plant.real_writer(PLANT_INPUTS)
        self._read = plant.real_reader(self.output_names)
        self.last_t = 0.0

    def initial_outputs(self) -> dict[str, float]:
        """The plant's outputs at the start (at rest for a zero road)."""
        return dict(zip(self.output_names, self._read(), strict=True))

    def tick(self, k: int) -> None:
        """Run tick ``k``; raises PlantStopped/PlantDiverged/FmuError from the plant."""
        h = self.h
        t = k * h
        cmd = self.link.command(t)
        zr = self.road_height(t)
        self._write((zr, cmd.current, cmd.c_demand))
        self.plant.do_step(t, h)
        y = self._read()
        t_next = (k + 1) * h
        if not math.isfinite(sum(y)):
            check_finite(self.output_names, y, t_next)
        outputs = dict(zip(self.output_names, y, strict=True))
        self.link.send(outputs, t_next)
        self.recorder.record((t_next, zr, *y, cmd.current, cmd.c_demand, cmd.age_s,
                              1.0 if cmd.failsafe else 0.0))
        self.last_t = t_next
        if (k + 1) % self.flush_every == 0:
            self.recorder.flush()
            if self.on_flush is not None:
                self.on_flush()
