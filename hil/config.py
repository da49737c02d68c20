"""The options of one bench run, validated in one place."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from can_protocol.bus_options import CanBusOptions, timing_from_dict
from can_protocol.reception import ECHO_WINDOW
from can_protocol.secoc import SecOcKeyError, load_key
from ecu.factory import SENSOR_MODES
from ecu.laws import LAW_NAMES
from hil.ecu_link.fault_injection import FaultPlan
from hil.errors import ConfigError
from hil.loop.scheduler import OVERRUN_STRATEGIES
from hil.plant.factory import DAMPERS
from hil.record.verdict import DEFAULT_OVERRUN_LIMIT_PER_10K

MAX_RATE_HZ = 20_000.0
ECU_MODES = ("spawn", "external")
CATCH_UP_MODES = ("wait", "race", "lockstep")
#: Sensors frames the ECU may be behind before a late tick waits for it (``--catch-up wait``):
#: 1 lets the ECU answer frame k while the bench computes tick k + 1, as it does on time.
DEFAULT_CATCH_UP_LAG = 1
TRACE_FORMATS = ("asc", "blf", "mf4")
#: How an offline run steps: compiled where that gives the Python loop's rows (auto), or the
#: Python loop always (the reference).
OFFLINE_LOOPS = ("auto", "python")


@dataclass
class RunConfig:
    """Everything that defines a run (SI units)."""

    road: str = "bump"
    road_options: dict = field(default_factory=dict)
    speed: float = 10.0
    duration: float | None = None
    seed: int = 0
    controller: str = "mixed"
    damper: str = "mr"
    sensors: str = "estimated"
    rate_hz: float = 1000.0
    offline: bool = False
    fmu: Path | None = None
    mapping: Path | None = None
    fmi_version: int = 2
    set_values: dict = field(default_factory=dict)
    law_options: dict = field(default_factory=dict)
    out: Path | None = None
    # python-can's bus options (can_protocol.bus_options); left None: python-can's config
    # file and CAN_* environment, then the bench's default bus
    interface: str | None = None
    channel: str | None = None
    bitrate: int | None = None  # [bit/s]; None: the timing's, else 500 kbit/s for the load
    fd: bool = False  # every frame CAN FD (SecOC frames are FD anyway)
    data_bitrate: int | None = None  # CAN FD data phase [bit/s]; None: the timing's, else 2M
    timing: dict | None = None  # python-can's bit timing (--timing) as its parameters
    bus_kwargs: dict = field(default_factory=dict)  # the bus class's own (--bus-kwargs)
    force_bus_load: bool = False
    ecu: str = "spawn"
    compare: str | None = "passive"
    max_overruns: int | None = None
    overrun_strategy: str = "queue"  # hil.loop.scheduler.OVERRUN_STRATEGIES
    watchdog_s: float = 0.020
    failsafe_current: float = 1.0
    trace_format: str | None = None
    channels_csv: bool = False
    realtime_setup: bool = True
    plots: bool = True
    quiet: bool = False
    faults: FaultPlan = field(default_factory=FaultPlan)
    coefficients: Path | None = None
    dbc: Path | None = None
    ecu_start_timeout_s: float = 30.0
    catch_up: str = "wait"
    catch_up_lag: int = DEFAULT_CATCH_UP_LAG  # Sensors frames the ECU may be behind a late tick
    overrun_limit_per_10k: float = DEFAULT_OVERRUN_LIMIT_PER_10K
    accept_degraded: bool = False
    floor_s: float = 0.0
    sensor_model: str = "perfect"  # a preset of hil.sensors or a TOML file
    frame_scaling: bool = True  # offline: every frame through the DBC's scaling
    offline_loop: str = "auto"  # OFFLINE_LOOPS
    ecu_compute_delay_s: float = 0.0
    ecu_period_s: float | None = None  # the ECU's own task period; None: answer each frame
    ecu_receive_spin_s: float | None = None  # the ECU's polling around a frame; None: its own
    standstill_s: float = 1.0  # the car at rest before the road starts (ECU calibration)
    secoc_key: Path | None = None  # SecOC key file (32 hex digits): authenticated CAN FD frames
    trace_channel: str | None = None  # channel name in the trace (UDP multicast: vcan0)
    full_trace: bool = False  # the bus monitor logs every frame it hears
    bus_monitor: bool = True  # count every frame on the bus in a separate process

    def validate(self) -> None:
        """Raise ConfigError (one line, naming the option and the fix) on a bad value."""
        if not self.rate_hz > 0:
            raise ConfigError(f"--rate must be > 0 Hz (got {self.rate_hz:g})")
        if self.rate_hz > MAX_RATE_HZ:
            raise ConfigError(f"--rate {self.rate_hz:g} Hz is above the maximum "
                              f"{MAX_RATE_HZ:g} Hz; choose a lower rate")
        if self.duration is not None and not self.duration > 0:
            raise ConfigError(f"--duration must be > 0 s (got {self.duration:g})")
        if self.seed < 0:
            raise ConfigError(f"--seed must be >= 0 (got {self.seed})")
        if not self.speed > 0:
            raise ConfigError(f"--speed must be > 0 m/s (got {self.speed:g})")
        if self.damper not in DAMPERS:
            raise ConfigError(f"unknown --damper '{self.damper}'; choose one of "
                              f"{', '.join(DAMPERS)}")
        if self.sensors not in SENSOR_MODES:
            raise ConfigError(f"unknown --sensors '{self.sensors}'; choose one of "
                              f"{', '.join(SENSOR_MODES)}")
        if self.ecu not in ECU_MODES:
            raise ConfigError(f"unknown --ecu '{self.ecu}'; choose spawn or external")
        if self.compare not in (None, "passive"):
            raise ConfigError(f"--compare takes 'passive' or 'none' (got '{self.compare}')")
        if self.trace_format is not None and self.trace_format not in TRACE_FORMATS:
            raise ConfigError(f"unknown --trace-format '{self.trace_format}'; choose one of "
                              f"{', '.join(TRACE_FORMATS)}")
        if self.overrun_strategy not in OVERRUN_STRATEGIES:
            raise ConfigError(f"unknown --overrun-strategy '{self.overrun_strategy}'; choose "
                              f"{' or '.join(OVERRUN_STRATEGIES)}")
        if self.offline_loop not in OFFLINE_LOOPS:
            raise ConfigError(f"unknown --offline-loop '{self.offline_loop}'; choose "
                              f"{' or '.join(OFFLINE_LOOPS)}")
        if self.catch_up not in CATCH_UP_MODES:
            raise ConfigError(f"unknown --catch-up '{self.catch_up}'; choose wait or race")
        if not 0 <= self.catch_up_lag < ECHO_WINDOW:
            raise ConfigError(f"--catch-up-lag must be 0..{ECHO_WINDOW - 1} frames (an answer "
                              f"later than {ECHO_WINDOW} frames is refused), got "
                              f"{self.catch_up_lag}")
        if not self.overrun_limit_per_10k >= 0:
            raise ConfigError("--overrun-limit must be >= 0 overruns per 10,000 ticks")
        if not self.floor_s >= 0:
            raise ConfigError(f"--floor must be >= 0 s (got {self.floor_s:g})")
        if not self.watchdog_s > 0:
            raise ConfigError("--watchdog-ms must be > 0")
        if not (self.ecu_compute_delay_s >= 0 and self.ecu_compute_delay_s < self.watchdog_s):
            raise ConfigError("--ecu-delay-ms must be >= 0 and below --watchdog-ms")
        if not (self.standstill_s >= 0 and self.standstill_s <= 60.0):
            raise ConfigError("--standstill must be between 0 and 60 s")
        if self.ecu_period_s is not None and not 0 < self.ecu_period_s < self.watchdog_s:
            raise ConfigError("--ecu-period-ms must be > 0 and below --watchdog-ms")
        spin = self.ecu_receive_spin_s
        if spin is not None and not (math.isfinite(spin) and 0 <= spin < self.watchdog_s):
            raise ConfigError("--ecu-receive-spin-us must be >= 0 and below --watchdog-ms")
        self.faults.validate()
        self._validate_bus_security()
        if self.faults.active and self.offline:
            raise ConfigError("fault injection needs a real-time run; drop --offline")
        if self.controller not in LAW_NAMES:
            raise ConfigError(f"unknown --controller '{self.controller}'; choose one of "
                              f"{', '.join(LAW_NAMES)}")

    def bus_options(self) -> CanBusOptions:
        """The run's python-can bus options as given (before python-can's configuration)."""
        return CanBusOptions.of(interface=self.interface, channel=self.channel,
                             bitrate=self.bitrate, fd=self.fd, data_bitrate=self.data_bitrate,
                             timing=timing_from_dict(self.timing), kwargs=self.bus_kwargs)

    def _validate_bus_security(self) -> None:
        if self.secoc_key is not None:
            if self.offline:
                raise ConfigError("--secoc authenticates CAN frames; an --offline run has no "
                                  "bus (drop one of them)")
            try:
                load_key(self.secoc_key)
            except SecOcKeyError as exc:
                raise ConfigError(f"--secoc: {exc}") from None
        if self.full_trace and not self.bus_monitor:
            raise ConfigError("--full-trace is written by the bus monitor; drop "
                              "--no-bus-monitor")
