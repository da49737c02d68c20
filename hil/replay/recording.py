"""A recorded run as replay needs it: its configuration, its CAN trace, and the ECU it ran.

The ECU is rebuilt from the ``ecu-run: parameters {...}`` line the spawned ECU wrote to
``ecu.log`` (vehicle, law and its options, MR model on or off); a run whose ECU was external
has no such line, and gets the ECU the bench would have spawned for it (the plant's
parameters, the run's controller). Errors are :class:`hil.errors.ConfigError`, one line.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import can

from can_protocol import FrameCodec, load_database
from can_protocol.trace import read_trace
from ecu.core import EcuCore
from ecu.factory import build_core
from ecu.node import NodeConfig
from ecu.params import SuspensionParams
from hil.config import flat_config
from hil.ecu_link.offline_ecu import vehicle_parameters
from hil.errors import ConfigError
from hil.plant.factory import plant_parameters
from hil.record.mdf import TRACE_MDF_NAME
from hil.record.summary import SUMMARY_NAME, read_summary
from hil.record.trace import CANDUMP_NAME

PARAMETERS_LINE = "ecu-run: parameters "


@dataclass
class RecordedRun:
    """A run folder's configuration (``summary.json``'s ``config``), trace and ECU."""

    folder: Path
    config: dict
    trace_path: Path
    frames: list[can.Message]
    ecu_parameters: dict
    ecu_source: str  # where ecu_parameters came from

    def codec(self) -> FrameCodec:
        """A fresh frame codec on the run's DBC (its E2E counters at zero)."""
        dbc = self.config.get("dbc")
        return FrameCodec(load_database(dbc)) if dbc else FrameCodec()

    def node_config(self) -> NodeConfig:
        """The ECU node's settings of the run (sensors, rate, failsafe, watchdog)."""
        c = self.config
        return NodeConfig(sensors=c.get("sensors", "estimated"),
                          rate=float(c.get("rate_hz", 1000.0)),
                          failsafe_current=float(c.get("failsafe_current", 1.0)),
                          watchdog=float(c.get("watchdog_s", 0.020)))

    def core(self, controller: str | None = None) -> EcuCore:
        """The ECU computation of the run, or with another control law ``controller``."""
        p = self.ecu_parameters
        law = controller or p["law"]
        options = (p.get("law_options") or {}) if law == p["law"] else {}
        return build_core(law, self.config.get("sensors", "estimated"),
                          params=SuspensionParams(**p["vehicle"]),
                          coefficients=self.config.get("coefficients"),
                          with_mr_model=bool(p.get("mr_model", True)), law_options=options)


def sensor_sim_times(record: list[can.Message], codec: FrameCodec, h: float) -> list[float]:
    """The simulated time [s] of every Sensors frame of ``record``: the bench's heartbeat
    (BenchStatus, 10 Hz) follows the Sensors frame of its tick and carries that tick's
    time; each later Sensors frame is one tick ``h`` [s] on. Frames before the first
    heartbeat count back from it (not below 0); without any heartbeat, k h."""
    sensors, status = codec.frame_id("Sensors"), codec.frame_id("BenchStatus")
    out: list[float] = []
    base, since = None, 0
    for msg in record:
        if msg.arbitration_id == status:
            t = float(codec.decode_payload("BenchStatus", msg.data)["sim_time"])
            if base is None:  # the frames so far end at this tick
                out = [max(0.0, t - (len(out) - 1 - i) * h) for i in range(len(out))]
            base, since = t, 0
        elif msg.arbitration_id == sensors:
            since += 1
            out.append(len(out) * h if base is None else base + since * h)
    return out


def _summary_config(folder: Path) -> dict:
    summary = read_summary(folder)
    if not isinstance(summary.get("config"), dict):
        raise ConfigError(f"{folder / SUMMARY_NAME} has no run config; is it a hil-run "
                          "summary?")
    if summary.get("mode") == "offline":
        raise ConfigError(f"{folder} is an offline run: it has no CAN trace to replay; "
                          "replay a real-time run")
    return summary


def _trace_path(folder: Path, trace: Path | None) -> Path:
    if trace is not None:
        path = trace if trace.is_absolute() or trace.exists() else folder / trace
    else:
        path = next((folder / n for n in (CANDUMP_NAME, TRACE_MDF_NAME)
                     if (folder / n).is_file()), folder / CANDUMP_NAME)
    if not path.is_file():
        raise ConfigError(f"no CAN trace {path}; give one with --trace (candump .log or .mf4)")
    return path


def _ecu_parameters(folder: Path, summary: dict) -> tuple[dict, str]:
    """The first ECU's parameters line of ``ecu.log``, else those the bench would spawn."""
    log = folder / "ecu.log"
    if log.is_file():
        for line in log.read_text(errors="replace").splitlines():
            if line.startswith(PARAMETERS_LINE):
                try:
                    return json.loads(line[len(PARAMETERS_LINE):]), "ecu.log"
                except ValueError:
                    break
    config = flat_config(summary["config"])
    fmu = summary.get("fmu")
    vehicle: dict = {}
    if fmu and Path(fmu).is_file():
        vehicle = vehicle_parameters(plant_parameters(Path(fmu), config.get("set_values") or {}))
    return ({"vehicle": vehicle, "law": config.get("controller", "mixed"),
             "law_options": config.get("law_options") or {},
             "mr_model": config.get("damper", "mr") == "mr"},
            "the run's config (no ecu.log parameters line)")


def load_run(folder: Path, trace: Path | None = None) -> RecordedRun:
    """Read a run folder for replay (ConfigError, one line, when it cannot be)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ConfigError(f"run folder {folder} does not exist")
    summary = _summary_config(folder)
    path = _trace_path(folder, trace)
    frames = read_trace(path)
    parameters, source = _ecu_parameters(folder, summary)
    return RecordedRun(folder, flat_config(summary["config"]), path, frames, parameters,
                       source)
