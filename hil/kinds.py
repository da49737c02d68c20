"""The names each choice option of a run takes, gathered from the registries that own them:
the roads (:data:`hil.road.ROAD_OPTIONS`), the dampers, the ECU's sensor modes and laws, how
the ECU is reached, the scheduler's overrun strategies, the catch-up modes, the offline
loops, the trace formats and the fault directions. :class:`hil.config.RunConfig` validates
against :data:`CHOICES` and the parser offers the same lists."""

from __future__ import annotations

from ecu.factory import SENSOR_MODES
from ecu.laws import LAW_NAMES
from hil.config import Choices
from hil.ecu_link.ecu_process import ECU_MODES
from hil.ecu_link.fault_injection import DIRECTIONS
from hil.loop.modes import CATCH_UP_MODES, OFFLINE_LOOPS
from hil.loop.scheduler import OVERRUN_STRATEGIES
from hil.plant.dampers import DAMPERS
from hil.record.trace import TRACE_FORMATS
from hil.road import ROAD_ALIASES, ROAD_OPTIONS

CHOICES = Choices(
    roads=ROAD_OPTIONS, road_aliases=ROAD_ALIASES,
    dampers=tuple(DAMPERS), sensor_modes=tuple(SENSOR_MODES), laws=tuple(LAW_NAMES),
    ecu_modes=ECU_MODES, overrun_strategies=tuple(OVERRUN_STRATEGIES),
    catch_up_modes=CATCH_UP_MODES, offline_loops=OFFLINE_LOOPS, trace_formats=TRACE_FORMATS,
    fault_directions=DIRECTIONS)
