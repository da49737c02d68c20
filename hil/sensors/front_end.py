"""The sensors of one run between the plant and the Sensors frame: the plant's outputs in,
what the sensors measure out (the true velocities of ``--sensors ideal`` pass untouched)."""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np

from can_protocol.signals import SENSOR_SIGNALS
from hil.sensors.channel import SensorChannel
from hil.sensors.spec import SensorModel


class SensorFrontEnd:
    """One :class:`SensorChannel` per signal of ``model``, each with its own noise stream
    (seeded from the model's seed and the signal's place in the frame)."""

    def __init__(self, model: SensorModel, h: float):
        self.model = model
        seeds = np.random.SeedSequence(model.seed).spawn(len(SENSOR_SIGNALS))
        self.channels = {name: SensorChannel(model.channels[name], h,
                                             np.random.default_rng(seed))
                         for name, seed in zip(SENSOR_SIGNALS, seeds, strict=True)
                         if name in model.channels and not model.channels[name].perfect}

    def measure(self, outputs: Mapping[str, float], t: float) -> dict[str, float]:
        """The values the sensors give at ``t`` [s] for the plant's ``outputs``."""
        measured = dict(outputs)
        for name, channel in self.channels.items():
            measured[name] = channel.read(outputs[name], t)
        return measured

    def saturated(self) -> dict[str, int]:
        """Readings beyond each sensor's range so far (only the sensors that saturated)."""
        return {n: c.saturated for n, c in self.channels.items() if c.saturated}


def front_end_for(model: SensorModel | None, h: float) -> SensorFrontEnd | None:
    """The front end of a run; None when the model is perfect (nothing to apply)."""
    if model is None or model.perfect:
        return None
    return SensorFrontEnd(model, h)


def sensors_part(front_end: SensorFrontEnd | None) -> dict | None:
    """The sensors' entry of summary.json: the model and how many readings each sensor held
    at its range (a real sensor's clipping, not a fault of the bench); None when perfect."""
    if front_end is None:
        return None
    return {"model": front_end.model.name, "saturated": front_end.saturated()}


def report_sensors(summary: dict, part: dict | None, say: Callable[[str], None]) -> None:
    """Put :func:`sensors_part`'s ``part`` into ``summary`` (``sensors``) and say when a
    sensor held readings at its range."""
    if part is None:
        return
    summary["sensors"] = part
    if part["saturated"]:
        say("note: sensors held readings at their range: " + ", ".join(
            f"{name} {n}x" for name, n in part["saturated"].items()))
