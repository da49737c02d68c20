"""The options of one bench run, by section, each section validating its own options.

A run's options fall in eight sections, in the order of the data flow and then what watches
and bends it: :class:`RoadOptions`, :class:`PlantOptions`, :class:`SensorOptions`,
:class:`EcuOptions`, :class:`BusOptions`, :class:`RecordingOptions`,
:class:`RealtimeOptions` and :class:`FaultOptions` (:data:`SECTIONS`). :class:`RunConfig`
is all of them at once, built with flat keyword fields (``RunConfig(road="iso8608",
rate_hz=2000.0)``); :meth:`RunConfig.by_section` is what ``summary.json`` records, and
:func:`flat_config` reads it back (also from folders written before the sections).

This module is a leaf of the bench: the names each choice option takes (road kinds, dampers,
laws, ...) come from the registries that own them, handed over as :class:`Choices` (the
bench's own set is :data:`hil.kinds.CHOICES`). Every refusal is one :class:`ConfigError`
line that names the option and what it takes, built from the same list the parser offers.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from can_protocol.bus_options import BUS_OPTION_KEYS, CanBusOptions, timing_from_dict
from can_protocol.reception import ECHO_WINDOW
from can_protocol.secoc import SecOcKeyError, key_of_options
from ecu.errors import EcuError
from ecu.laws import check_law_options
from hil.baselines import COMPARE_CHOICES, COMPARE_PASSIVE_DAMPER
from hil.errors import ConfigError

MAX_RATE_HZ = 20_000.0
#: Sensors frames the ECU may be behind before a late tick waits for it (``--catch-up wait``):
#: 1 lets the ECU answer frame k while the bench computes tick k + 1, as it does on time.
DEFAULT_CATCH_UP_LAG = 1
#: More overruns per 10,000 ticks than this make a real-time run degraded (``--overrun-limit``).
DEFAULT_OVERRUN_LIMIT_PER_10K = 100.0
#: A road option's command-line flag where it is not ``--`` and its name with dashes.
_ROAD_FLAGS = {"csv_path": "--road-file"}


@dataclass(frozen=True)
class Choices:
    """The names each choice option takes, from the registries that own them.

    ``roads`` maps each road kind to the options it reads besides its duration
    (``hil.road.ROAD_OPTIONS``), ``road_aliases`` other names of a kind to it; the others are
    tuples of names."""

    roads: Mapping[str, tuple[str, ...]]
    road_aliases: Mapping[str, str]
    dampers: tuple[str, ...]
    sensor_modes: tuple[str, ...]
    laws: tuple[str, ...]
    ecu_modes: tuple[str, ...]
    overrun_strategies: tuple[str, ...]
    catch_up_modes: tuple[str, ...]
    offline_loops: tuple[str, ...]
    trace_formats: tuple[str, ...]
    fault_directions: tuple[str, ...]


def choose(flag: str, value: object, names: Sequence[str]) -> None:
    """ConfigError ``unknown --flag 'x'; choose one of a, b, c`` unless ``value`` is one of
    ``names`` (the one list the parser offers too)."""
    if value not in names:
        raise ConfigError(f"unknown {flag} '{value}'; choose one of "
                          f"{', '.join(str(n) for n in names)}")


def _either(names: Sequence[str]) -> str:
    """``a``, ``a or b``, ``a, b or c``."""
    return " or ".join(filter(None, (", ".join(names[:-1]), names[-1])))


def road_flag(name: str) -> str:
    """The command-line flag of the road option ``name`` (``csv_path`` -> ``--road-file``)."""
    return _ROAD_FLAGS.get(name, "--" + name.replace("_", "-"))


@dataclass
class RoadOptions:
    """The road: its kind, the options of that kind (``road_options``, as
    :func:`hil.road.make_road` takes them), the speed [m/s] of the kinds that read one (None:
    not given, the road's own), the duration [s] (None: the road's own), the seed of the
    random road (taken by every kind, so that a sweep may cross roads and seeds; only
    iso8608 draws from it)."""

    road: str = "bump"
    road_options: dict = field(default_factory=dict)
    speed: float | None = None
    duration: float | None = None
    seed: int = 0

    def check_road(self, choices: Choices) -> None:
        """Refuse an unknown kind, and an option given that the kind does not read (naming
        the kinds it belongs to)."""
        kind = str(self.road).strip().lower()
        kind = choices.road_aliases.get(kind, kind)
        choose("--road", kind, tuple(choices.roads))
        given = dict(self.road_options)
        if self.speed is not None:
            given["speed"] = self.speed
        for name in given:
            if name in choices.roads[kind]:
                continue
            owners = [k for k, names in choices.roads.items() if name in names and k != kind]
            where = (f"an option of --road {_either(owners)}" if owners
                     else "not a road option")
            raise ConfigError(f"{road_flag(name)} is {where}, not of --road {self.road}; "
                              f"drop it")
        if self.speed is not None and not self.speed > 0:
            raise ConfigError(f"--speed must be > 0 m/s (got {self.speed:g})")
        if self.duration is not None and not self.duration > 0:
            raise ConfigError(f"--duration must be > 0 s (got {self.duration:g})")
        if self.seed < 0:
            raise ConfigError(f"--seed must be >= 0 (got {self.seed})")


@dataclass
class PlantOptions:
    """The plant: its FMU (None: the embedded quarter car of ``fmi_version``), the mapping of
    the bench's roles to its variables, the damper, start values by variable name."""

    damper: str = "mr"
    fmu: Path | None = None
    mapping: Path | None = None
    fmi_version: int = 2
    set_values: dict = field(default_factory=dict)

    def check_plant(self, choices: Choices) -> None:
        """Refuse an unknown damper or FMI version (the files are checked by the plan)."""
        choose("--damper", self.damper, choices.dampers)
        choose("--fmi", self.fmi_version, (2, 3))


@dataclass
class SensorOptions:
    """What the ECU is given (``sensors``: a mode of :data:`ecu.factory.SENSOR_MODES`) and what
    the car's sensors make of the plant's outputs (``sensor_model``: a preset or TOML file)."""

    sensors: str = "estimated"
    sensor_model: str = "perfect"

    def check_sensors(self, choices: Choices) -> None:
        """Refuse an unknown sensor mode (the model is read by the plan)."""
        choose("--sensors", self.sensors, choices.sensor_modes)


@dataclass
class EcuOptions:
    """The ECU and the bench's side of the way to it: the law and its options, the MR
    coefficients, spawned or external, its timing [s], the bench's watchdog [s] and
    failsafe current [A]."""

    controller: str = "mixed"
    law_options: dict = field(default_factory=dict)
    coefficients: Path | None = None
    ecu: str = "spawn"
    ecu_start_timeout_s: float = 30.0
    ecu_compute_delay_s: float = 0.0
    ecu_period_s: float | None = None  # the ECU's own task period; None: answer each frame
    ecu_receive_spin_s: float | None = None  # the ECU's polling around a frame; None: its own
    watchdog_s: float = 0.020
    failsafe_current: float = 1.0

    def check_ecu(self, choices: Choices) -> None:
        """Refuse an unknown law or law option (naming the valid ones), a value of the wrong
        type, and timings that do not fit inside the watchdog time."""
        choose("--controller", self.controller, choices.laws)
        try:
            check_law_options(self.controller, self.law_options)
        except EcuError as exc:
            raise ConfigError(f"--law-option: {exc}") from None
        choose("--ecu", self.ecu, choices.ecu_modes)
        if not self.watchdog_s > 0:
            raise ConfigError("--watchdog-ms must be > 0")
        if not (self.ecu_compute_delay_s >= 0 and self.ecu_compute_delay_s < self.watchdog_s):
            raise ConfigError("--ecu-delay-ms must be >= 0 and below --watchdog-ms")
        if self.ecu_period_s is not None and not 0 < self.ecu_period_s < self.watchdog_s:
            raise ConfigError("--ecu-period-ms must be > 0 and below --watchdog-ms")
        spin = self.ecu_receive_spin_s
        if spin is not None and not (math.isfinite(spin) and 0 <= spin < self.watchdog_s):
            raise ConfigError("--ecu-receive-spin-us must be >= 0 and below --watchdog-ms")
        if not self.ecu_start_timeout_s > 0:
            raise ConfigError("--ecu-start-timeout must be > 0 s")


@dataclass
class BusOptions:
    """The CAN bus (python-can's interface and channel, bit rates [bit/s]), the CAN database,
    SecOC, and whether offline frames go through the DBC's scaling. The python-can options
    (can_protocol.bus_options) left None take python-can's config file and CAN_*
    environment, then the bench's default bus."""

    interface: str | None = None
    channel: str | None = None
    bitrate: int | None = None  # [bit/s]; None: the timing's, else 500 kbit/s for the load
    fd: bool = False  # every frame CAN FD (SecOC frames are FD anyway)
    data_bitrate: int | None = None  # CAN FD data phase [bit/s]; None: the timing's, else 2M
    timing: dict | None = None  # python-can's bit timing (--timing) as its parameters
    bus_kwargs: dict = field(default_factory=dict)  # the bus class's own (--bus-kwargs)
    force_bus_load: bool = False
    dbc: Path | None = None
    secoc_key: Path | None = None  # SecOC key file (32 hex digits): authenticated CAN FD frames
    secoc_readable_key_ok: bool = False  # accept a key file its group or others can read
    frame_scaling: bool = True  # offline: every frame through the DBC's scaling

    def check_bus(self, offline: bool) -> None:
        """Refuse python-can's bus options offline, a CAN database that no frame goes
        through, a SecOC key offline, one that cannot be read or that others can read (unless
        ``secoc_readable_key_ok``)."""
        given = self.bus_options().sources
        if offline and given:
            flags = ", ".join("--bus-kwargs " + k if k not in BUS_OPTION_KEYS
                              else "--" + k.replace("_", "-") for k in given)
            raise ConfigError(f"{flags}: python-can's bus options; each applies only to a "
                              "real-time run (an --offline run has no bus; drop one of them)")
        if self.dbc is not None and offline and not self.frame_scaling:
            raise ConfigError("--dbc scales the frames; with --no-frame-scaling an --offline "
                              "run has none (drop one of them)")
        if self.secoc_key is not None and offline:
            raise ConfigError("--secoc authenticates CAN frames; an --offline run has no "
                              "bus (drop one of them)")
        try:
            key_of_options(self.secoc_key, self.secoc_readable_key_ok)
        except SecOcKeyError as exc:
            raise ConfigError(f"--secoc: {exc}") from None

    @staticmethod
    def bus_fields(options: CanBusOptions) -> dict:
        """The fields of python-can's bus options (the inverse of :meth:`bus_options`)."""
        timing = dict(options.timing) if options.timing is not None else None
        return {"interface": options.interface, "channel": options.channel,
                "bitrate": options.bitrate, "fd": options.fd,
                "data_bitrate": options.data_bitrate, "timing": timing,
                "bus_kwargs": dict(options.kwargs)}

    def bus_options(self) -> CanBusOptions:
        """The run's python-can bus options as given (before python-can's configuration)."""
        return CanBusOptions.of(interface=self.interface, channel=self.channel,
                                bitrate=self.bitrate, fd=self.fd,
                                data_bitrate=self.data_bitrate,
                                timing=timing_from_dict(self.timing), kwargs=self.bus_kwargs)


@dataclass
class RecordingOptions:
    """What the run leaves: its folder (``overwrite``: an old folder's contents removed
    first), the baseline it is compared with, the extra trace format, CSV, figures, the trace's
    channel name, the bus monitor and its full trace, the progress line."""

    out: Path | None = None
    overwrite: bool = False
    compare: str | None = COMPARE_PASSIVE_DAMPER  # the passive damper (hil.baselines)
    trace_format: str | None = None
    channels_csv: bool = False
    plots: bool = True
    quiet: bool = False
    trace_channel: str | None = None  # channel name in the trace (UDP multicast: vcan0)
    full_trace: bool = False  # the bus monitor logs every frame it hears
    bus_monitor: bool = True  # count every frame on the bus in a separate process

    def check_recording(self, choices: Choices) -> None:
        """Refuse an unknown baseline or trace format, a full trace without its monitor."""
        choose("--compare", "none" if self.compare is None else self.compare, COMPARE_CHOICES)
        if self.trace_format is not None:
            choose("--trace-format", self.trace_format, choices.trace_formats)
        if self.overwrite and self.out is None:
            raise ConfigError("--overwrite applies to the folder given with --out; the "
                              "default run folder is always a new one")
        if self.full_trace and not self.bus_monitor:
            raise ConfigError("--full-trace is written by the bus monitor; drop "
                              "--no-bus-monitor")


@dataclass
class RealtimeOptions:
    """How the run is paced: its rate [Hz], offline (one process, no bus, and its loop) or
    real time (overruns, catch-up, priority set-up, the machine's floor [s]), the standstill
    before the road [s]."""

    rate_hz: float = 1000.0
    offline: bool = False
    offline_loop: str = "auto"  # hil.kinds.CHOICES.offline_loops
    standstill_s: float = 1.0  # the car at rest before the road starts (ECU calibration)
    max_overruns: int | None = None
    overrun_strategy: str = "queue"  # hil.loop.scheduler.OVERRUN_STRATEGIES
    overrun_limit_per_10k: float = DEFAULT_OVERRUN_LIMIT_PER_10K
    accept_degraded: bool = False
    catch_up: str = "wait"
    catch_up_lag: int = DEFAULT_CATCH_UP_LAG  # Sensors frames the ECU may be behind a late tick
    realtime_setup: bool = True
    floor_s: float = 0.0

    def check_realtime(self, choices: Choices) -> None:
        """Refuse a rate, limit or duration out of range and an unknown mode."""
        if not self.rate_hz > 0:
            raise ConfigError(f"--rate must be > 0 Hz (got {self.rate_hz:g})")
        if self.rate_hz > MAX_RATE_HZ:
            raise ConfigError(f"--rate {self.rate_hz:g} Hz is above the maximum "
                              f"{MAX_RATE_HZ:g} Hz; choose a lower rate")
        choose("--offline-loop", self.offline_loop, choices.offline_loops)
        choose("--overrun-strategy", self.overrun_strategy, choices.overrun_strategies)
        choose("--catch-up", self.catch_up, choices.catch_up_modes)
        if not 0 <= self.catch_up_lag < ECHO_WINDOW:
            raise ConfigError(f"--catch-up-lag must be 0..{ECHO_WINDOW - 1} frames (an answer "
                              f"later than {ECHO_WINDOW} frames is refused), got "
                              f"{self.catch_up_lag}")
        if not self.overrun_limit_per_10k >= 0:
            raise ConfigError("--overrun-limit must be >= 0 overruns per 10,000 ticks")
        if self.max_overruns is not None and self.max_overruns < 0:
            raise ConfigError(f"--max-overruns must be >= 0 (got {self.max_overruns})")
        if not self.floor_s >= 0:
            raise ConfigError(f"--floor must be >= 0 s (got {self.floor_s:g})")
        if not (self.standstill_s >= 0 and self.standstill_s <= 60.0):
            raise ConfigError("--standstill must be between 0 and 60 s")

@dataclass
class FaultPlan:
    """What to inject (shares in [0, 1], times in s of simulated time)."""

    drop: float = 0.0
    corrupt: float = 0.0
    duplicate: float = 0.0
    delay: float = 0.0  # share of frames delayed
    delay_s: float = 0.005
    direction: str = "both"
    kill_ecu_at: float | None = None
    restart_ecu_after: float | None = None
    freeze_sensors_at: float | None = None
    freeze_for: float | None = None
    cpu_hog: bool = False
    seed: int = 1

    def validate(self, directions: Sequence[str]) -> None:
        """One-line ConfigError naming the bad option (``directions``: those the injector
        knows)."""
        for name in ("drop", "corrupt", "duplicate", "delay"):
            share = getattr(self, name)
            if not 0.0 <= share <= 1.0:
                raise ConfigError(f"--{name} is a share of frames in [0, 1] (got {share:g})")
        choose("--fault-direction", self.direction, directions)
        for name in ("kill_ecu_at", "restart_ecu_after", "freeze_sensors_at", "freeze_for"):
            v = getattr(self, name)
            if v is not None and v < 0:
                raise ConfigError(f"--{name.replace('_', '-')} must be >= 0 s (got {v:g})")
        if self.delay_s < 0:
            raise ConfigError("--delay-ms must be >= 0")
        if self.restart_ecu_after is not None and self.kill_ecu_at is None:
            raise ConfigError("--restart-ecu-after restarts a killed ECU; add --kill-ecu-at")
        if self.freeze_for is not None and self.freeze_sensors_at is None:
            raise ConfigError("--freeze-for is how long --freeze-sensors-at lasts; add it")
        default = FaultPlan()
        if not self.any_frame_fault:
            for name, flag in (("direction", "--fault-direction"), ("seed", "--fault-seed")):
                if getattr(self, name) != getattr(default, name):
                    raise ConfigError(f"{flag} applies to the frame faults (--drop, --corrupt, "
                                      "--duplicate, --delay); add one or drop it")
        if self.delay_s != default.delay_s and not self.delay:
            raise ConfigError("--delay-ms is the delay of the frames --delay holds; add --delay")

    @property
    def any_frame_fault(self) -> bool:
        return any((self.drop, self.corrupt, self.duplicate, self.delay))

    @property
    def active(self) -> bool:
        return (self.any_frame_fault or self.kill_ecu_at is not None or self.cpu_hog
                or self.freeze_sensors_at is not None)


@dataclass
class FaultOptions:
    """Fault injection (real time only): the :class:`FaultPlan`."""

    faults: FaultPlan = field(default_factory=FaultPlan)

    def check_faults(self, choices: Choices, offline: bool) -> None:
        """Refuse a bad plan, and any fault in an offline run."""
        self.faults.validate(choices.fault_directions)
        if self.faults.active and offline:
            raise ConfigError("fault injection needs a real-time run; drop --offline")


#: The fields that only a real-time run reads, with their flags: given (not their default)
#: for an offline run they are refused.
REALTIME_ONLY = {
    "interface": "--interface", "channel": "--channel", "bitrate": "--bitrate", "fd": "--fd",
    "data_bitrate": "--data-bitrate", "timing": "--timing", "bus_kwargs": "--bus-kwargs",
    "force_bus_load": "--force-bus-load", "ecu": "--ecu",
    "ecu_start_timeout_s": "--ecu-start-timeout", "ecu_receive_spin_s": "--ecu-receive-spin-us",
    "trace_format": "--trace-format", "trace_channel": "--log-channel",
    "full_trace": "--full-trace", "bus_monitor": "--no-bus-monitor",
    "max_overruns": "--max-overruns", "overrun_strategy": "--overrun-strategy",
    "overrun_limit_per_10k": "--overrun-limit", "catch_up": "--catch-up",
    "catch_up_lag": "--catch-up-lag", "realtime_setup": "--no-rt-setup", "floor_s": "--floor"}
#: The fields that only an offline run reads: given for a real-time run they are refused.
OFFLINE_ONLY = {"offline_loop": "--offline-loop", "frame_scaling": "--no-frame-scaling"}


#: Section name (as in ``summary.json``) -> its class, in the order of the data flow.
SECTIONS: dict[str, type] = {
    "road": RoadOptions, "plant": PlantOptions, "sensors": SensorOptions, "ecu": EcuOptions,
    "bus": BusOptions, "recording": RecordingOptions, "realtime": RealtimeOptions,
    "faults": FaultOptions}


@dataclass
class RunConfig(FaultOptions, RealtimeOptions, RecordingOptions, BusOptions, EcuOptions,
                SensorOptions, PlantOptions, RoadOptions):
    """Everything that defines a run (SI units): the fields of every section of
    :data:`SECTIONS`, given flat (``RunConfig(road="sine", rate_hz=2000.0)``)."""

    def validate(self, choices: Choices) -> None:
        """Raise ConfigError (one line, naming the option and the fix) on a bad value, each
        section in turn (the names of choice options from ``choices``)."""
        self.check_road(choices)
        self.check_plant(choices)
        self.check_sensors(choices)
        self.check_ecu(choices)
        self.check_bus(self.offline)
        self.check_recording(choices)
        self.check_realtime(choices)
        self.check_faults(choices, self.offline)
        self._check_mode_options()

    def _check_mode_options(self) -> None:
        """Refuse an option of the other mode (real time or offline) given for this one."""
        defaults = RunConfig()
        wrong, mode = ((REALTIME_ONLY, "a real-time run; drop it or --offline") if self.offline
                       else (OFFLINE_ONLY, "an --offline run; drop it or add --offline"))
        for name, flag in wrong.items():
            if getattr(self, name) != getattr(defaults, name):
                raise ConfigError(f"{flag} applies only to {mode}")

    def by_section(self) -> dict[str, dict[str, Any]]:
        """The options as JSON by section (paths as text, the fault plan as a table), as
        ``summary.json`` records them."""
        return {name: {f.name: _json(getattr(self, f.name)) for f in dataclasses.fields(cls)}
                for name, cls in SECTIONS.items()}


def section_of(name: str) -> str:
    """The section (a key of :data:`SECTIONS`) that owns the RunConfig field ``name``."""
    for section, cls in SECTIONS.items():
        if name in {f.name for f in dataclasses.fields(cls)}:
            return section
    raise KeyError(name)


def _json(value: object) -> object:
    if dataclasses.is_dataclass(value):
        return dataclasses.asdict(value)
    return str(value) if isinstance(value, Path) else value


def flat_config(recorded: Mapping[str, Any] | None) -> dict[str, Any]:
    """A recorded config (``summary.json``'s ``config``) as one flat table of RunConfig's
    field names, whether recorded by section or flat (folders written before the
    sections)."""
    recorded = dict(recorded or {})
    if not all(isinstance(recorded.get(name), dict) for name in ("road", "plant", "ecu")):
        return recorded
    flat: dict[str, Any] = {}
    for name in SECTIONS:
        flat.update(recorded.get(name) or {})
    return flat
