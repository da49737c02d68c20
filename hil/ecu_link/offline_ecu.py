"""The ECU's view of the plant: its vehicle parameters, and the ECU core of an offline run,
built the same way ``ecu-run`` builds it."""

from __future__ import annotations

import math
from collections.abc import Mapping

from can_protocol import FrameCodec, load_database
from ecu.core import EcuCore
from ecu.factory import build_core
from ecu.params import SuspensionParams
from ecu.timing import EcuTiming
from hil.config import RunConfig
from hil.ecu_link.command import ActuatorCommand, BenchWatchdog
from hil.ecu_link.in_process import FrameScaling, InProcessLink

#: FMU parameter name -> SuspensionParams field.
VEHICLE_NAMES = {"ms": "ms", "mu": "mu", "ks": "ks", "ku": "ku", "c_passive": "c_passive",
                 "c_min": "c_min", "c_max": "c_max", "I_max": "i_max"}


def vehicle_parameters(fmu_params: Mapping[str, float]) -> dict[str, float]:
    """The plant's parameters (model description, then ``--set``) as the ECU names them."""
    return {VEHICLE_NAMES[k]: float(v) for k, v in fmu_params.items() if k in VEHICLE_NAMES}


def build_offline_core(config: RunConfig, fmu_params: Mapping[str, float]) -> EcuCore:
    """An EcuCore whose vehicle parameters are the plant FMU's."""
    params = SuspensionParams(**vehicle_parameters(fmu_params))
    return build_core(config.controller, config.sensors, params=params,
                      coefficients=config.coefficients, with_mr_model=config.damper == "mr",
                      law_options=dict(config.law_options))


def ecu_timing(config: RunConfig, h: float) -> EcuTiming:
    """The ECU's timing of a run; an own period starts half a bench step after the bench's
    clock, so that no task falls on a tick's start (where the order would be a race)."""
    return EcuTiming(config.ecu_compute_delay_s, config.ecu_period_s,
                     0.5 * h if config.ecu_period_s is not None else 0.0)


def offline_link(config: RunConfig, core: EcuCore, h: float) -> InProcessLink:
    """The in-process link of an offline run: the DBC's scaling of every frame (unless
    ``frame_scaling`` is off), the ECU's timing in simulated time, and the bench's watchdog
    as in real time (its failsafe: ``config.failsafe_current`` and the core's c_passive, the
    plant's)."""
    scaling = None
    if config.frame_scaling:
        codec = FrameCodec(load_database(config.dbc)) if config.dbc else FrameCodec()
        scaling = FrameScaling(codec)
    watchdog = BenchWatchdog(config.watchdog_s, ActuatorCommand(
        config.failsafe_current, core.params.c_passive, math.inf, True))
    return InProcessLink(core, h, config.sensors == "ideal", scaling, ecu_timing(config, h),
                         watchdog)
