"""What a sensor model is made of: one :class:`ChannelSpec` per measured signal, the presets
and the TOML file that define them (docs/sensors.md lists the data sheets behind the values).

Every effect is off at zero (or None); ``perfect`` has none, so the Sensors frame carries the
plant's outputs with only the DBC's scaling, as before sensor models existed.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

from can_protocol.signals import SENSOR_SIGNALS
from hil.errors import ConfigError
from hil.plant.binding import OUTPUT_ROLES
from hil.units import quantity

G = 9.80665  # standard gravity [m/s2]
DROPOUT_MODES = ("stuck", "zero")


@dataclass(frozen=True)
class Dropout:
    """The sensor fails at ``at_s`` for ``for_s`` (None: to the end): it repeats its last
    value (``stuck``) or reads 0 (``zero``)."""

    at_s: float
    for_s: float | None = None
    mode: str = "stuck"


@dataclass(frozen=True)
class ChannelSpec:
    """One sensor, in the unit of its signal (m/s2 or m); zero or None switches an effect off.

    noise_density: white noise, one-sided [unit/sqrt(Hz)] (before the anti-alias filter).
    bias: constant offset [unit]; bias_drift: its linear change [unit/s]; bias_walk: a random
    walk of the bias [unit/s/sqrt(Hz)]. bandwidth_hz: -3 dB point of the anti-alias filter
    (second-order Butterworth). resolution: converter step [unit]; range: full scale +-[unit]
    (saturated beyond). jitter_s: RMS error of the sampling instant [s]. dropout: a failure.
    """

    noise_density: float = 0.0
    bias: float = 0.0
    bias_drift: float = 0.0
    bias_walk: float = 0.0
    bandwidth_hz: float | None = None
    resolution: float = 0.0
    range: float | None = None
    jitter_s: float = 0.0
    dropout: Dropout | None = None

    @property
    def perfect(self) -> bool:
        """True when no effect is on."""
        return self == ChannelSpec()


@dataclass(frozen=True)
class SensorModel:
    """A sensor for each signal of the Sensors frame, a name and the seed of its noise."""

    name: str = "perfect"
    channels: dict[str, ChannelSpec] = field(default_factory=dict)
    seed: int = 1

    @property
    def perfect(self) -> bool:
        """True when no channel has an effect (the front end can be skipped)."""
        return all(c.perfect for c in self.channels.values())

    def only(self, effect: str) -> SensorModel:
        """This model with one effect kept on every channel (the error budget's 'alone')."""
        keep = {name: replace(ChannelSpec(), **{effect: getattr(spec, effect)})
                for name, spec in self.channels.items()}
        return replace(self, name=f"{self.name}:{effect}", channels=keep)

    def check(self, rate_hz: float) -> None:
        """ConfigError (one line) when a value cannot be used at the bench's rate."""
        for name, spec in self.channels.items():
            _check_channel(f"sensor model '{self.name}', {name}", spec, rate_hz)


EFFECTS: tuple[str, ...] = tuple(f.name for f in fields(ChannelSpec))
#: The unit of each effect, ``{}`` standing for the unit of the channel's signal (a value
#: written with a unit in a file, ``"20 mg"``, is converted to it).
EFFECT_UNITS = {"noise_density": "({})/sqrt(Hz)", "bias": "{}", "bias_drift": "({})/s",
                "bias_walk": "({})/s/sqrt(Hz)", "bandwidth_hz": "Hz", "resolution": "{}",
                "range": "{}", "jitter_s": "s"}


def _check_channel(where: str, spec: ChannelSpec, rate_hz: float) -> None:
    for f in ("noise_density", "bias_walk", "resolution", "jitter_s"):
        value = getattr(spec, f)
        if not (math.isfinite(value) and value >= 0):
            raise ConfigError(f"{where}: {f} must be a finite number >= 0 (got {value!r})")
    for f in ("bias", "bias_drift"):
        if not math.isfinite(getattr(spec, f)):
            raise ConfigError(f"{where}: {f} must be finite")
    if spec.range is not None and not (math.isfinite(spec.range) and spec.range > 0):
        raise ConfigError(f"{where}: range must be > 0 (got {spec.range!r})")
    bw = spec.bandwidth_hz
    if bw is not None and not (math.isfinite(bw) and 0 < bw < 0.45 * rate_hz):
        raise ConfigError(f"{where}: bandwidth_hz {bw!r} must be > 0 and below 0.45 x the "
                          f"loop rate ({0.45 * rate_hz:g} Hz at {rate_hz:g} Hz)")
    if spec.jitter_s > 0.5 / rate_hz:
        raise ConfigError(f"{where}: jitter_s {spec.jitter_s:g} s exceeds half a step")
    d = spec.dropout
    if d is not None and (d.mode not in DROPOUT_MODES or not d.at_s >= 0
                          or (d.for_s is not None and not d.for_s > 0)):
        raise ConfigError(f"{where}: dropout needs at_s >= 0, for_s > 0 and mode "
                          f"{' or '.join(DROPOUT_MODES)}")


def _mg(x: float) -> float:
    return x * 1e-3 * G


def _ug_rthz(x: float) -> float:
    return x * 1e-6 * G


#: The presets (docs/sensors.md gives the source of each value).
PRESETS: dict[str, SensorModel] = {
    "perfect": SensorModel("perfect", {}),
    "typical": SensorModel("typical", {
        "body_acc": ChannelSpec(noise_density=_ug_rthz(150), bias=_mg(20),
                                bias_drift=_mg(0.5) / 60.0, bandwidth_hz=280.0,
                                resolution=_mg(0.98), range=2 * G, jitter_s=10e-6),
        "wheel_acc": ChannelSpec(noise_density=_ug_rthz(150), bias=_mg(20),
                                 bias_drift=_mg(0.5) / 60.0, bandwidth_hz=280.0,
                                 resolution=_mg(7.8), range=16 * G, jitter_s=10e-6),
        "susp_defl": ChannelSpec(noise_density=2.2e-6, bias=0.5e-3, bandwidth_hz=200.0,
                                 resolution=0.2 / 4096, range=0.1, jitter_s=10e-6),
    }),
    "worst": SensorModel("worst", {
        "body_acc": ChannelSpec(noise_density=_ug_rthz(300), bias=_mg(60),
                                bias_drift=_mg(1.0) * 2 / 60.0, bandwidth_hz=145.0,
                                resolution=_mg(1.95), range=4 * G, jitter_s=50e-6),
        "wheel_acc": ChannelSpec(noise_density=_ug_rthz(300), bias=_mg(60),
                                 bias_drift=_mg(1.0) * 2 / 60.0, bandwidth_hz=145.0,
                                 resolution=_mg(7.8), range=16 * G, jitter_s=50e-6),
        "susp_defl": ChannelSpec(noise_density=6.6e-6, bias=2.0e-3, bandwidth_hz=100.0,
                                 resolution=0.2 / 4096, range=0.1, jitter_s=50e-6),
    }),
}


def _dropout_from_table(where: str, d: object) -> Dropout:
    if not isinstance(d, dict) or "at_s" not in d or set(d) - {"at_s", "for_s", "mode"}:
        raise ConfigError(f"{where}: dropout is a table with at_s, for_s, mode")
    times = {k: quantity(d[k], "s", f"{where}: dropout {k}") for k in ("at_s", "for_s")
             if k in d}
    return Dropout(**{**d, **times})


def _channel_from_table(where: str, table: object, signal: str) -> ChannelSpec:
    if not isinstance(table, dict):
        raise ConfigError(f"{where}: expected a table of sensor values")
    known = set(EFFECTS)
    unknown = sorted(set(table) - known)
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(unknown)}; known: "
                          f"{', '.join(EFFECTS)}")
    values = dict(table)
    if "dropout" in values:
        values["dropout"] = _dropout_from_table(where, values["dropout"])
    for key, value in values.items():
        if key != "dropout":
            values[key] = quantity(value, EFFECT_UNITS[key].format(OUTPUT_ROLES[signal]),
                                   f"{where}: {key}")
    return ChannelSpec(**values)


def read_sensor_file(path: Path) -> SensorModel:
    """A sensor model from a TOML file: an optional ``base`` preset, ``seed``, and one table
    per signal (``[body_acc]``, ``[wheel_acc]``, ``[susp_defl]``) whose keys replace the
    base's values: a number in SI (the signal's unit, :data:`EFFECT_UNITS`), or a number with
    its unit as text (``"20 mg"``, ``"150 ug/sqrt(Hz)"``, ``"10 us"``), converted.
    ConfigError (one line) on any problem."""
    try:
        data = tomllib.loads(Path(path).read_text())
    except OSError as exc:
        raise ConfigError(f"sensor model file '{path}': {exc.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"sensor model file '{path}' is not TOML ({exc})") from None
    extra = sorted(set(data) - {"base", "seed", *SENSOR_SIGNALS})
    if extra:
        raise ConfigError(f"sensor model file '{path}': unknown entry {extra[0]!r}; use base, "
                          f"seed and the tables {', '.join(SENSOR_SIGNALS)}")
    base_name = data.get("base", "perfect")
    if base_name not in PRESETS:
        raise ConfigError(f"sensor model file '{path}': unknown base {base_name!r}; choose "
                          f"{', '.join(PRESETS)}")
    base = PRESETS[base_name]
    seed = data.get("seed", base.seed)
    if not isinstance(seed, int) or isinstance(seed, bool):
        raise ConfigError(f"sensor model file '{path}': seed must be an integer")
    channels = dict(base.channels)
    for name in SENSOR_SIGNALS:
        if name in data:
            where = f"sensor model file '{path}', [{name}]"
            own = _channel_from_table(where, data[name], name)
            given = {k: getattr(own, k) for k in data[name]}
            channels[name] = replace(channels.get(name, ChannelSpec()), **given)
    return SensorModel(Path(path).stem, channels, seed)


def sensor_model(text: str) -> SensorModel:
    """A preset by name, or the TOML file at ``text``."""
    if text in PRESETS:
        return PRESETS[text]
    if text.endswith(".toml") or Path(text).exists():
        return read_sensor_file(Path(text))
    raise ConfigError(f"unknown --sensor-model '{text}'; choose {', '.join(PRESETS)} or give "
                      "a TOML file (docs/sensors.md)")
