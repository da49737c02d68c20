"""The offline mode: the plant and an in-process link stepped as fast as the machine goes.

The ticks run compiled (:mod:`hil.loop.compiled`, the same rows bit for bit) where they can,
else in Python (:class:`hil.loop.tick.PlantLoop`); ``offline_loop = "python"`` asks for the
Python loop. The result's ``_loop`` says which ran, and why not the compiled one.
"""

from __future__ import annotations

from collections.abc import Callable

from hil.ecu_link.command import EcuLink
from hil.errors import FmuError
from hil.loop.compiled import compiled_loop
from hil.loop.interrupts import stop_words
from hil.loop.plan import RunPlan
from hil.loop.tick import PlantLoop, channel_layout
from hil.plant.factory import opened_plant, start_values_for
from hil.record.channels import ChannelRecorder, run_metadata
from hil.sensors import front_end_for, sensors_part


def run_plant_offline(plan: RunPlan, link_factory: Callable[[object], EcuLink],
                      needs: frozenset[str] = frozenset()) -> dict:
    """Run ``plan`` with the link ``link_factory(plant)`` gives; return the channel arrays,
    plus ``_stop`` (None when the run reached its end, else who stopped it, why and when;
    ``_interrupt``: the KeyboardInterrupt of a user's stop), ``_notes``, ``_loop`` and
    ``_sensors`` (:func:`hil.sensors.sensors_part`). The channels recorded up to a stop or an
    error are written."""
    names, units = channel_layout()
    plan.folder.mkdir(parents=True, exist_ok=True)
    recorder = ChannelRecorder(plan.folder, names, units, plan.n_ticks,
                               metadata=run_metadata(plan.config, plan.fmu, plan.road.describe(),
                                                     "offline"), csv=plan.config.channels_csv)
    outcome: dict = {"_loop": "python"}
    try:
        outcome.update(_step_all(plan, recorder, link_factory, needs))
    finally:
        recorder.close()
    data = {n: recorder.column(n) for n in names}
    data.update(outcome)
    return data


def _step_all(plan: RunPlan, recorder: ChannelRecorder,
              link_factory: Callable[[object], EcuLink], needs: frozenset[str]) -> dict:
    """``_stop``, ``_notes`` and ``_loop`` of the run."""
    with opened_plant(plan.fmu, plan.config.mapping) as (plant, binding):
        plant.initialize(0.0, {**binding.parameters,
                              **start_values_for(plant, plan.start_values, binding.notes)})
        link = link_factory(plant)
        loop = PlantLoop(plant, plan.road.height, link, recorder, plan.h, binding=binding,
                         needs=needs, sensors=front_end_for(plan.sensor_model, plan.h))
        readings = loop.start_readings(plan.config.standstill_s)
        link.start(readings[0][1], readings[0][0])
        compiled, ran = compiled_loop(loop, link, plan.config.offline_loop)
        out = {"_stop": None, "_notes": binding.notes, "_loop": ran}
        try:
            if compiled is not None:
                compiled.standstill(readings[1:])
                compiled.run(plan.n_ticks)
                if compiled.python_from is not None:
                    out["_loop"] = (f"python (from {compiled.python_from} on, compiled "
                                    "before: the ECU refused a sample as implausible)")
            else:
                for t, reading in readings[1:]:
                    link.send(reading, t)
                for k in range(plan.n_ticks):
                    loop.tick(k)
        except FmuError as exc:  # Discard, terminate, NaN or an FMI error status mid-run
            out["_stop"] = {"by": "plant", "reason": str(exc), "at_s": loop.last_t}
        except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM (hil.loop.interrupts)
            out["_stop"] = {"by": "user", "reason": f"interrupted ({stop_words(exc)})",
                            "at_s": loop.last_t}
            out["_interrupt"] = exc
        out["_sensors"] = sensors_part(loop.sensors)
    return out
