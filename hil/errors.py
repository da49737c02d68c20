"""Exceptions of the HIL bench (a bus that will not open is can_protocol's
``BusUnavailableError``; the ECU's own errors are ``ecu.errors.EcuError``).

    HilError                 every error the bench raises on purpose
     +-- ConfigError         bad option or input file; the CLI exits with code 2
     +-- FmuError            an FMI call failed; carries the FMU's own logged message
     |    +-- PlantStopped   the FMU ended the run itself (Discard, terminateSimulation)
     |    +-- PlantDiverged  an output became NaN or Inf
     +-- EcuProcessError     the ECU process did not come up or died
     +-- RealtimeAbort       too many overruns under the abort policy
     +-- RecordError         a record (channels, trace) could not be written
"""

from __future__ import annotations


class HilError(Exception):
    """Base class of the bench's errors."""


class ConfigError(HilError):
    """A bad option, file or value given by the user."""


class FmuError(HilError):
    """An FMI call failed; the message includes what the FMU logged."""


class PlantStopped(FmuError):
    """The FMU asked to end the simulation (FMI 2 Discard/terminated, FMI 3 terminateSimulation)."""


class PlantDiverged(FmuError):
    """An FMU output became NaN or Inf."""


class EcuProcessError(HilError):
    """The ECU process did not start, did not answer or died."""


class RealtimeAbort(HilError):
    """The run was aborted by the overrun policy."""


class RecordError(HilError):
    """A record of the run (channels, trace, replay report) could not be written or read."""
