"""Every option of every command does what it says, or is refused in one line.

The options are read from the parsers themselves (``hil-run`` and its subcommands,
``ecu-run``, ``can-trace``, ``plant-fmu``), so a new option cannot escape: the test fails
when a parser has an option that :data:`TABLE` does not name, or the table names one that
no parser has. Each entry says how the option's effect is shown:

- :class:`Recorded`: an offline ``hil-run`` (in this process, 0.05 s) with the option; its
  value in ``summary.json``'s config (section, field) and, where it has one, its effect in
  the run (ticks, files, numbers) checked by ``effect``;
- :class:`Refused`: the combination gives one line ``hil-run: error: ...``, exit 2, and no
  run folder;
- :class:`RealtimeOnly`: refused with ``--offline`` in one line, and the config a real-time
  run of the option makes records it (section, field, value), without running;
- :class:`Raises`: ``--debug``: the error of a bad input is raised (the traceback), not
  one line;
- :class:`Covered`: shown by the named test file, which must give the flag (the first
  version of this walker; entries move to the kinds above as they are written here). An
  option no test gives yet is marked ``GAP``: an expected failure, strict, so that the
  entry must change when a test for it appears.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import signal
import sys
import threading
from dataclasses import dataclass
from pathlib import Path

import can
import numpy as np
import pytest

import plant_fmu
from can_protocol.bus_options import CanBusOptions
from can_protocol.errors import CanProtocolError
from can_protocol.trace_cli import build_parser as can_trace_parser
from can_protocol.trace_cli import main as can_trace
from ecu.cli import build_parser as ecu_run_parser
from ecu.cli import main as ecu_run
from ecu.cli import run_summary, setup_from_args
from ecu.errors import ParameterError
from ecu.node import EcuNode
from hil.cli import SUBCOMMANDS
from hil.cli import build_parser as hil_run_parser
from hil.cli import main as hil_run
from hil.cli.characterize import settings_from_args
from hil.cli.experiment import options_from_args
from hil.cli.run import config_from_args
from hil.cli.sweep import heatmap_axes, run_options
from hil.config import RunConfig
from hil.errors import ConfigError, HilError
from mr_rig.records import RigSettings
from plant_fmu.cli import _parser as plant_fmu_parser
from sweep.spec import read_sweep

REPO = Path(__file__).resolve().parents[2]
#: The options every offline run of the walk takes besides the one under test.
BASE = ["--offline", "--duration", "0.05", "--compare", "none", "--no-plots", "--quiet"]


@dataclass(frozen=True)
class Recorded:
    argv: tuple[str, ...]
    section: str
    field: str
    value: object
    effect: object = None  # (folder, summary) -> None, asserting the option's effect


@dataclass(frozen=True)
class Refused:
    argv: tuple[str, ...]
    words: str


@dataclass(frozen=True)
class RealtimeOnly:
    argv: tuple[str, ...]
    section: str
    field: str
    value: object


@dataclass(frozen=True)
class Raises:
    """With the option the error of ``argv`` is raised (its traceback shown), not one line."""

    argv: tuple[str, ...]
    error: type


@dataclass(frozen=True)
class Covered:
    test: str
    mention: str | None = None  # what the test gives it as, when not the flag itself


GAP = "GAP"  # no test shows the option's effect yet (see the module docstring)


def _ticks(n):
    def check(folder, summary):
        assert summary["ticks_recorded"] == n
    return check


def _file(name, present=True):
    def check(folder, summary):
        assert (folder / name).exists() == present, sorted(p.name for p in folder.iterdir())
    return check


def _road(key, value):
    def check(folder, summary):
        assert summary["road"][key] == value, summary["road"]
    return check


def _no_pngs(folder, summary):
    assert not list(folder.glob("*.png"))


def _baseline(folder, summary):
    assert (folder / "baseline" / "channels.mf4").is_file() and summary["baseline"]["metrics"]


def _overwritten(folder, summary):
    assert not (folder / "old.txt").exists()


def _road_file(tmp: Path) -> Path:
    path = tmp / "road.csv"
    t = np.linspace(0.0, 1.0, 101)
    path.write_text("t,z\n" + "\n".join(f"{a:g},{0.01 * a:g}" for a in t) + "\n")
    return path


#: hil-run (no subcommand): option -> how its effect is shown. ``{road_file}``,
#: ``{tmp}`` are filled in per test.
HIL_RUN = {
    "--road": Recorded(("--road", "sine"), "road", "road", "sine", _road("name", "sine")),
    "--road-class": Recorded(("--road", "iso8608", "--road-class", "D"), "road",
                             "road_options", {"road_class": "D"}, _road("road_class", "D")),
    "--road-file": Recorded(("--road", "csv", "--road-file", "{road_file}"), "road",
                            "road_options", {"csv_path": "{road_file}"}),
    "--speed": Recorded(("--speed", "20"), "road", "speed", 20.0, _road("speed_mps", 20.0)),
    "--duration": Recorded(("--duration", "0.03"), "road", "duration", 0.03, _ticks(30)),
    "--seed": Recorded(("--road", "iso8608", "--seed", "3"), "road", "seed", 3,
                       _road("seed", 3)),
    "--height": Recorded(("--height", "0.05"), "road", "road_options", {"height": 0.05},
                         _road("height_m", 0.05)),
    "--length": Recorded(("--length", "4"), "road", "road_options", {"length": 4.0},
                         _road("length_m", 4.0)),
    "--freq": Recorded(("--road", "sine", "--freq", "2"), "road", "road_options",
                       {"freq": 2.0}, _road("freq_hz", 2.0)),
    "--amplitude": Recorded(("--road", "sine", "--amplitude", "0.02"), "road", "road_options",
                            {"amplitude": 0.02}, _road("amplitude_m", 0.02)),
    "--noise": Recorded(("--road", "iso8608", "--noise", "literal"), "road", "road_options",
                        {"noise": "literal"}),
    "--controller": Recorded(("--controller", "skyhook"), "ecu", "controller", "skyhook"),
    "--damper": Recorded(("--damper", "ideal"), "plant", "damper", "ideal"),
    "--sensors": Recorded(("--sensors", "ideal"), "sensors", "sensors", "ideal"),
    "--sensor-model": Recorded(("--sensor-model", "typical"), "sensors", "sensor_model",
                               "typical"),
    "--ecu-delay-ms": Recorded(("--ecu-delay-ms", "2"), "ecu", "ecu_compute_delay_s", 0.002),
    "--ecu-period-ms": Recorded(("--ecu-period-ms", "2"), "ecu", "ecu_period_s", 0.002),
    "--fmu": Refused(("--fmu", "/nonexistent.fmu"), "does not exist"),
    "--map": Refused(("--map", "/nonexistent.toml"), "nonexistent.toml"),
    "--check": Covered("tests/hil/test_third_party_check.py"),
    "--coefficients": Refused(("--coefficients", "/nonexistent.json"), "nonexistent.json"),
    "--fmi": Recorded(("--fmi", "3"), "plant", "fmi_version", 3),
    "--law-option": Recorded(("--controller", "sh-add", "--law-option", "alpha=12"), "ecu",
                             "law_options", {"alpha": 12}),
    "--set": Recorded(("--set", "ms=300"), "plant", "set_values", {"ms": 300}),
    "--rate": Recorded(("--rate", "2000"), "realtime", "rate_hz", 2000.0, _ticks(100)),
    "--offline": Recorded((), "realtime", "offline", True),
    "--standstill": Recorded(("--standstill", "0.5"), "realtime", "standstill_s", 0.5),
    "--offline-loop": Recorded(("--offline-loop", "python"), "realtime", "offline_loop",
                               "python"),
    "--ecu": RealtimeOnly(("--ecu", "external"), "ecu", "ecu", "external"),
    "--ecu-start-timeout": RealtimeOnly(("--ecu-start-timeout", "5"), "ecu",
                                        "ecu_start_timeout_s", 5.0),
    "--catch-up": RealtimeOnly(("--catch-up", "race"), "realtime", "catch_up", "race"),
    "--catch-up-lag": RealtimeOnly(("--catch-up-lag", "0"), "realtime", "catch_up_lag", 0),
    "--overrun-limit": RealtimeOnly(("--overrun-limit", "5"), "realtime",
                                    "overrun_limit_per_10k", 5.0),
    "--ecu-receive-spin-us": RealtimeOnly(("--ecu-receive-spin-us", "50"), "ecu",
                                          "ecu_receive_spin_s", 50e-6),
    "--floor": RealtimeOnly(("--floor", "1"), "realtime", "floor_s", 1.0),
    "--accept-degraded": Recorded(("--accept-degraded",), "realtime", "accept_degraded", True),
    "--overrun-strategy": RealtimeOnly(("--overrun-strategy", "skip"), "realtime",
                                       "overrun_strategy", "skip"),
    "--max-overruns": RealtimeOnly(("--max-overruns", "3"), "realtime", "max_overruns", 3),
    "--watchdog-ms": Recorded(("--watchdog-ms", "30"), "ecu", "watchdog_s", 0.03),
    "--failsafe-current": Recorded(("--failsafe-current", "0.5"), "ecu", "failsafe_current",
                                   0.5),
    "--no-rt-setup": RealtimeOnly(("--no-rt-setup",), "realtime", "realtime_setup", False),
    # python-can's bus options (opts-bus wires them end to end; tests/hil/test_bus_options_run)
    "--channel": RealtimeOnly(("-i", "udp_multicast", "--channel", "239.74.1.2"), "bus",
                              "channel", "239.74.1.2"),
    "--interface": RealtimeOnly(("--interface", "udp_multicast"), "bus", "interface",
                                "udp_multicast"),
    "--bitrate": RealtimeOnly(("-b", "250000"), "bus", "bitrate", 250000),
    "--fd": RealtimeOnly(("--fd",), "bus", "fd", True),
    "--data-bitrate": RealtimeOnly(("--fd", "--data-bitrate", "4000000"), "bus",
                                   "data_bitrate", 4000000),
    "--timing": RealtimeOnly(("--timing", "f_clock=8000000", "brp=2", "tseg1=5", "tseg2=2",
                              "sjw=2", "nof_samples=1"), "bus", "timing",
                             {"f_clock": 8000000, "brp": 2, "tseg1": 5, "tseg2": 2,
                              "sjw": 2, "nof_samples": 1}),
    "--bus-kwargs": RealtimeOnly(("--bus-kwargs", "port=43117"), "bus", "bus_kwargs",
                                 {"port": 43117}),
    "--dbc": Refused(("--dbc", "/nonexistent.dbc", "--offline"), "nonexistent.dbc"),
    "--no-frame-scaling": Recorded(("--no-frame-scaling",), "bus", "frame_scaling", False),
    "--force-bus-load": RealtimeOnly(("--force-bus-load",), "bus", "force_bus_load", True),
    "--secoc": Refused(("--secoc", "/nonexistent.key", "--offline"), "--secoc"),
    "--secoc-readable-key-ok": Refused(("--secoc-readable-key-ok",),
                                       "applies to a --secoc key file"),
    "--drop": Refused(("--drop", "0.1", "--offline"), "fault injection needs a real-time run"),
    "--corrupt": Refused(("--corrupt", "0.1", "--offline"), "needs a real-time run"),
    "--duplicate": Refused(("--duplicate", "0.1", "--offline"), "needs a real-time run"),
    "--delay": Refused(("--delay", "0.1", "--offline"), "needs a real-time run"),
    "--delay-ms": Refused(("--delay-ms", "3"), "add --delay"),
    "--fault-direction": Refused(("--fault-direction", "to-ecu"), "add one or drop it"),
    "--fault-seed": Refused(("--fault-seed", "7"), "applies to the frame faults"),
    "--kill-ecu-at": Refused(("--kill-ecu-at", "0.5", "--offline"), "needs a real-time run"),
    "--restart-ecu-after": Refused(("--restart-ecu-after", "0.5"), "add --kill-ecu-at"),
    "--freeze-sensors-at": Refused(("--freeze-sensors-at", "0.5", "--offline"),
                                   "needs a real-time run"),
    "--freeze-for": Refused(("--freeze-for", "0.5"), "add it"),
    "--cpu-hog": Refused(("--cpu-hog", "--offline"), "needs a real-time run"),
    "--out": Recorded((), "recording", "out", "{out}", _file("summary.json")),
    "--overwrite": Recorded(("--overwrite",), "recording", "overwrite", True, _overwritten),
    # (--overwrite without --out: refused, test_an_option_that_does_not_apply_is_refused)
    "--compare": Recorded(("--compare", "passive-damper"), "recording", "compare",
                          "passive-damper",
                          _baseline),
    "--trace-format": RealtimeOnly(("--trace-format", "blf"), "recording", "trace_format",
                                   "blf"),
    "--csv": Recorded(("--csv",), "recording", "channels_csv", True, _file("channels.csv")),
    "--no-plots": Recorded((), "recording", "plots", False, _no_pngs),
    "--log-channel": RealtimeOnly(("--log-channel", "can1"), "recording", "trace_channel",
                                  "can1"),
    "--full-trace": RealtimeOnly(("--full-trace",), "recording", "full_trace", True),
    "--no-bus-monitor": RealtimeOnly(("--no-bus-monitor",), "recording", "bus_monitor", False),
    "--quiet": Recorded((), "recording", "quiet", True),
    "--debug": Raises(("--rate", "0"), ConfigError),
}

# --- ecu-run and can-trace: the kinds of their checks (the tests are at the end) -------

@dataclass(frozen=True)
class EcuShown:
    """``ecu-run`` with ``argv`` (on python-can's ``virtual`` bus, in this process): the
    option lands in the node's settings and in its ``--summary`` record at ``key`` (a path
    of keys) as ``value``; ``effect(node, setup)`` asserts what it changes; each
    ``(argv, words)`` of ``bad`` is refused in one line holding ``words``, exit 2.
    ``{coefficients}``, ``{dbc}``, ``{key}`` are files made per test (:func:`_ecu_files`);
    ``bus``: the bus options (python-can's ``virtual`` has no CAN FD, which --secoc needs)."""

    argv: tuple[str, ...]
    key: tuple[str, ...]
    value: object
    bad: tuple[tuple[tuple[str, ...], str], ...] = ()
    effect: object = None
    bus: tuple[str, ...] = ("-i", "virtual", "-c", "every-option")


@dataclass(frozen=True)
class ShownBy:
    """Shown by the test function ``test`` of this file."""

    test: str


def _estimator_is_ideal(node, setup):
    assert setup.core.parameters()["estimator"] == "ideal" and node.ideal


def _period_is_the_tick(node, setup):
    assert node.dt == pytest.approx(0.005, rel=1e-12)


def _held(node, setup):
    assert setup.config.timing.compute_delay == pytest.approx(0.0025, rel=1e-12)
    assert not setup.config.timing.ideal


def _coefficients_from_the_file(node, setup):
    assert setup.core.inverse_model.to_dict()["i_max"] == 2.0  # the file's, not 3.5


def _ids_from_the_dbc(node, setup):
    assert setup.codec.frame_id("EcuStatus") == 0x302  # the file's, not the shipped 0x300


def _secured(node, setup):
    assert setup.options.fd and node.secoc is not None  # secured frames are CAN FD


def _spins_in_real_time(node, setup):
    # help: "default with --realtime: 15 % of the period, at most 100" us; 15 % of 1 ms
    assert node.receive_spin == pytest.approx(100e-6, rel=1e-12)


ECU_RUN = {
    "--sensors": EcuShown(("--sensors", "ideal"), ("sensors",), "ideal",
                          ((("--sensors", "true"), "invalid choice: 'true'"),),
                          _estimator_is_ideal),
    "--compute-delay-ms": EcuShown(("--compute-delay-ms", "2.5"),
                                   ("timing", "compute_delay_s"), 0.0025,
                                   ((("--compute-delay-ms", "-1"), "compute delay must be >= 0"),
                                    (("--compute-delay-ms", "x"), "invalid float value")),
                                   _held),
    "--period-ms": EcuShown(("--period-ms", "5"), ("timing", "period_s"), 0.005,
                            ((("--period-ms", "0"), "ECU period must be > 0"),),
                            _period_is_the_tick),
    "--vehicle": EcuShown(("--vehicle", "ms=300", "--vehicle", "ks=21000"),
                          ("parameters", "vehicle"), {"ms": 300.0, "ks": 21000.0},
                          ((("--vehicle", "mass=300"), "unknown vehicle parameter(s) mass"),
                           (("--vehicle", "ms"), "give NAME=NUMBER, got 'ms'"))),
    "--law-option": EcuShown(("--controller", "sh-add", "--law-option", "alpha=12"),
                             ("parameters", "law_options"), {"alpha": 12.0},
                             ((("--controller", "sh-add", "--law-option", "alpha=abc"),
                               "give NAME=NUMBER, got 'alpha=abc'"),
                              (("--controller", "sh-add", "--law-option", "beta=1"),
                               "has no option 'beta'; its options: alpha"))),
    "--failsafe-current": EcuShown(("--failsafe-current", "0.5"),
                                   ("options", "failsafe_current_a"), 0.5,
                                   ((("--failsafe-current", "-5"), "must be >= 0 A"),
                                    (("--failsafe-current", "99"),
                                     "99 A is above the damper's i_max 3.5 A"))),
    "--failsafe-period-ms": EcuShown(("--failsafe-period-ms", "5"),
                                     ("options", "failsafe_period_s"), 0.005,
                                     ((("--failsafe-period-ms", "0"), "failsafe_period"),)),
    "--coefficients": EcuShown(("--coefficients", "{coefficients}"),
                               ("options", "coefficients"), "{coefficients}",
                               ((("--coefficients", "{tmp}/none.json"), "cannot read"),
                                (("--coefficients", "{coefficients}", "--no-mr-model"),
                                 "--coefficients does not apply with --no-mr-model")),
                               _coefficients_from_the_file),
    "--dbc": EcuShown(("--dbc", "{dbc}"), ("options", "dbc"), "{dbc}",
                      ((("--dbc", "/etc/hostname"), "does not parse"),),
                      _ids_from_the_dbc),
    "--secoc": EcuShown(("--secoc", "{key}"), ("options", "secoc_key_file"), "{key}",
                        ((("--secoc", "{tmp}/none.key"), "cannot read the SecOC key file"),),
                        _secured, ("-i", "udp_multicast", "-c", "239.74.163.250")),
    "--realtime": EcuShown(("--realtime", "1"), ("options", "realtime_priority"), 1,
                           ((("--realtime", "-1"), "SCHED_FIFO priority 1..99, or 0"),
                            (("--realtime", "100"), "SCHED_FIFO priority 1..99, or 0")),
                           _spins_in_real_time),
    "--receive-spin-us": EcuShown(("--receive-spin-us", "40"), ("options", "receive_spin_s"),
                                  40e-6, ((("--receive-spin-us", "-1"), "must be >= 0 us"),)),
    "--debug": ShownBy("test_ecu_run_debug_raises_the_error_itself"),
}

CAN_TRACE = {
    "--dbc": ShownBy("test_can_trace_reads_the_dbc_given_or_refuses_it_in_one_line"),
    "--debug": ShownBy("test_can_trace_debug_raises_the_error_itself"),
}

# --- end of the ecu-run / can-trace kinds -------------------------------------------------


#: The other commands and subcommands: "prog --flag" -> the test that shows its effect, or
#: GAP. (The first version of the walker: these move to checks of their own here; hil-run's
#: subcommands' own checks are :data:`OTHERS`' entries of kind :class:`Shown`, below.)
OTHERS = {
    "hil-run sweep --debug": Raises(("sweep", "/proc/version", "--out", "/nonexistent/sw"),
                                    HilError),
    "hil-run replay --debug": Raises(("replay", "/nonexistent-run"), HilError),
    "hil-run recover --debug": Raises(("recover", "/nonexistent-run"), HilError),
    "hil-run recover --force": Covered("tests/hil/test_stops.py"),
    "hil-run check --map": Covered("tests/hil/test_third_party_check.py"),
    "hil-run check --controller": Covered("tests/hil/test_third_party_check.py"),
    "hil-run check --damper": Covered("tests/hil/test_third_party_check.py"),
    "hil-run characterize --cycles": Covered("tests/hil/test_honest_plants.py"),
    "hil-run characterize --current-step": Covered("tests/hil/test_honest_plants.py"),
    "hil-run characterize --fmi-version": Covered("tests/ecu/test_mr_rig_fit.py"),
    "hil-run characterize --fmu": Covered("tests/hil/test_honest_plants.py"),
    "hil-run characterize --coefficients": Covered("tests/hil/test_honest_plants.py"),
    "hil-run characterize --no-plots": Covered("tests/hil/test_honest_plants.py"),
    # an external replay over --bus-kwargs port=P on both sides, recorded in replay.json
    **{f"hil-run replay {flag}": Covered("tests/hil/test_replay.py")
       for flag in ("--channel", "--interface", "--bus-kwargs")},
    "hil-run sweep --out": Covered("tests/sweep/test_sweep_runs.py"),
    "hil-run sweep --workers": Covered("tests/sweep/test_sweep_runs.py"),
    "hil-run sweep --scheduler": Covered("tests/sweep/test_sweep_runs.py"),
    "hil-run sweep --keep-runs": Covered("tests/sweep/test_sweep_runs.py"),
    "hil-run sweep --no-figures": Covered("tests/sweep/test_sweep_runs.py"),
    "hil-run replay --ecu": Covered("tests/hil/test_replay.py"),
    "hil-run replay --controller": Covered("tests/hil/test_replay.py"),
    "hil-run replay --tolerance": Covered("tests/hil/test_replay.py"),
    "hil-run replay --trace": Covered("tests/hil/test_replay.py"),
    "hil-run replay --out": Covered("tests/hil/test_replay.py"),
    "hil-run replay --overwrite": Covered("tests/hil/test_replay.py"),
    **{f"ecu-run {flag}": Covered("tests/ecu/test_node_process.py")
       for flag in ("--channel", "--interface", "--bus-kwargs")},
    # refused in one line where udp_multicast cannot take them (a real ecu-run process)
    **{f"ecu-run {flag}": Covered("tests/hil/test_bus_options_run.py")
       for flag in ("--bitrate", "--data-bitrate", "--timing")},
    "ecu-run --fd": Covered("tests/hil/test_bus_options_run.py"),
    "ecu-run --controller": Covered("tests/ecu/test_node_process.py"),
    "ecu-run --rate": Covered("tests/ecu/test_node_process.py"),
    "ecu-run --watchdog-ms": Covered("tests/ecu/test_node_process.py"),
    "ecu-run --secoc-readable-key-ok": Covered("tests/hil/test_secret_key.py",
                                               "READABLE_KEY_OPTION"),
    "ecu-run --no-mr-model": Covered("tests/ecu/test_node_process.py"),
    "ecu-run --summary": Covered("tests/ecu/test_node_process.py"),
    **{f"ecu-run {flag}": check for flag, check in ECU_RUN.items()},
    **{f"can-trace {flag}": check for flag, check in CAN_TRACE.items()},
    "can-trace --secoc": Covered("tests/hil/test_secret_key.py"),
    "can-trace --secoc-readable-key-ok": Covered("tests/hil/test_secret_key.py",
                                                 "READABLE_KEY_OPTION"),
    "can-trace decode --csv": Covered("tests/can_protocol/test_can_trace.py"),
    "can-trace stats --json": Covered("tests/bench/test_smoke.py"),
    "can-trace plot --output": Covered("tests/can_protocol/test_can_trace.py", '"-o"'),
    "plant-fmu path --model": Covered("tests/plant_fmu/test_build.py"),
    "plant-fmu path --fmi": Covered("tests/plant_fmu/test_build.py"),
}


# --- hil-run's subcommands: checks of their own (each shows the option in the settings the
# subcommand builds from its arguments, or its one-line refusal with exit 2) ---------------

@dataclass(frozen=True)
class Shown:
    """Shown here: ``check(tmp_path, capsys)`` asserts the option's effect or refusal."""

    check: object


#: (argv, the Linux-free hil-run options every bus check below gives)
BUS_ARGV = {"--bitrate": (("-b", "250000"), "bitrate", 250000),
            "--fd": (("--fd",), "fd", True),
            "--data-bitrate": (("--fd", "--data-bitrate", "4000000"), "data_bitrate", 4000000),
            "--timing": (("--timing", "f_clock=8000000", "brp=2", "tseg1=5", "tseg2=2", "sjw=2",
                          "nof_samples=1"), "timing", {"f_clock": 8000000, "brp": 2, "tseg1": 5,
                                                       "tseg2": 2, "sjw": 2, "nof_samples": 1}),
            "--channel": (("--channel", "239.74.1.2"), "channel", "239.74.1.2"),
            "--interface": (("-i", "udp_multicast"), "interface", "udp_multicast"),
            "--bus-kwargs": (("--bus-kwargs", "port=43117"), "bus_kwargs", {"port": 43117})}


def _args(*argv) -> argparse.Namespace:
    argv = [str(a) for a in argv]
    args = hil_run_parser(argv).parse_args(argv)
    args.argv = argv
    return args


def _refused(capsys, argv, words: str) -> None:
    """One line ``hil-run[ SUBCOMMAND]: error: ...`` with ``words``, exit 2 (argparse's own
    refusals end in SystemExit)."""
    try:
        code, err = _hil(argv, capsys)
    except SystemExit as exc:
        code, err = exc.code, capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("hil-run"), err
    assert ": error: " in lines[0], lines[0]
    assert words in lines[0], lines[0]


def _write(folder: Path, name: str, text: str) -> Path:
    (folder / name).write_text(text)
    return folder / name


def _ours() -> Path:
    return plant_fmu.fmu_path("quarter_car", 2)


def _check_quiet(tmp_path, capsys):
    """--quiet prints the problems and the verdict line, not the variables' listing."""
    assert hil_run(["check", str(_ours())]) == 0
    full = capsys.readouterr().out.splitlines()
    assert hil_run(["check", str(_ours()), "--quiet"]) == 0
    quiet = capsys.readouterr().out.splitlines()
    assert any("FMI 2.0, co-simulation" in ln for ln in full), full
    assert quiet == full[-len(quiet):] and len(quiet) < len(full), quiet
    assert quiet[-1].endswith("0 error(s), 0 warning(s); the bench can run it"), quiet


def _check_sensors(tmp_path, capsys):
    """--sensors names the ECU's sensor mode in the roles it needs of the plant: a plant with
    the three measured outputs and no velocities runs mixed with estimated sensors, not with
    ideal ones (they read the velocities); a mode the bench does not have is refused."""
    pytest.importorskip("pythonfmu")
    sys.path.insert(0, str(REPO / "tests" / "hil" / "fmus"))
    builders = importlib.import_module("builders")
    fmu = builders.build_pythonfmu("ThirdPartyCar.py", tmp_path)
    mapping = _write(tmp_path, "map.toml", MAP_MEASURED)
    check = ["check", str(fmu), "--map", str(mapping), "--controller", "mixed", "--damper",
             "passive", "--sensors"]
    assert hil_run([*check, "estimated"]) == 0, capsys.readouterr().out
    capsys.readouterr()
    assert hil_run([*check, "ideal"]) == 1
    out = capsys.readouterr().out
    assert "mixed with ideal sensors needs body_vel; the mapping binds none" in out, out
    _refused(capsys, [*check, "psychic"], "--sensors")


def _check_vcan_channel(tmp_path, capsys):
    """--channel names the interface: a name Linux refuses, and one that exists but is not a
    CAN interface (lo), are refused in one line naming it (root or not, nothing created)."""
    _refused(capsys, ["vcan-setup", "--channel", "a-name-too-long-for-linux"],
             "'a-name-too-long-for-linux' is not a Linux interface name")
    _refused(capsys, ["vcan-setup", "--channel", "lo"], "lo exists and is not a CAN interface")


def _check_rig(flag, value, field, expected):
    def check(tmp_path, capsys):
        settings = settings_from_args(_args("characterize", tmp_path / "rig", flag, value))
        assert getattr(settings, field) == expected, settings
        assert getattr(RigSettings(), field) != expected  # not the default
    return check


def _check_rig_currents(tmp_path, capsys):
    """--i-max is the highest current of 0, step, ..., i-max [A]; one that is not a multiple
    of the step is refused (it was rounded to another current)."""
    settings = settings_from_args(_args("characterize", tmp_path / "rig", "--i-max", "2",
                                        "--current-step", "0.5"))
    assert settings.currents == (0.0, 0.5, 1.0, 1.5, 2.0)
    _refused(capsys, ["characterize", tmp_path / "rig", "--i-max", "3.6"],
             "--i-max 3.6 A is not a multiple of --current-step 0.25 A")
    assert not (tmp_path / "rig").exists()


def _paper(tmp_path, *argv):
    return options_from_args(_args("experiment", "paper", "--out", tmp_path / "p", *argv))


def _check_experiment(flag, argv, field, expected, paper_only=False):
    """The option lands in the settings ``experiment paper`` runs; one of paper alone is
    refused for hil-error (it would be ignored)."""
    def check(tmp_path, capsys):
        given, want = _fill(argv, tmp_path, tmp_path), _filled(expected, tmp_path, tmp_path)
        opts = _paper(tmp_path, *given)
        assert _matches(_value(opts, field), want), opts
        if paper_only:
            _refused(capsys, ["experiment", "hil-error", "--out", tmp_path / "e", *given],
                     f"{flag} applies to experiment paper, not hil-error")
        else:
            err = options_from_args(_args("experiment", "hil-error", "--out", tmp_path / "p",
                                          *given))
            assert _matches(_value(err, field), want), err
    return check


def _value(opts, field: str):
    value = getattr(opts, field)
    if isinstance(value, dict):  # the bus fields: the ones given
        return {k: v for k, v in value.items() if v not in (None, False, {})}
    return str(value) if isinstance(value, Path) else value


def _check_quick(tmp_path, capsys):
    """--quick: 20 s class C, 9 Fig. 4 points, no extra seeds, real-time runs <= 10 s."""
    full, quick = _paper(tmp_path), _paper(tmp_path, "--quick")
    assert (full.c_duration, full.fig4_points, full.rt_duration) == (60.0, 25, None)
    assert (quick.c_duration, quick.fig4_points, quick.extra_seeds, quick.rt_duration) == (
        20.0, 9, (), 10.0) and quick.quick
    assert _paper(tmp_path, "--quick", "--rt-duration", "3").rt_duration == 3.0


def _check_skip_realtime(tmp_path, capsys):
    """--skip-realtime lands; a real-time option beside it (it would be ignored) is refused."""
    assert _paper(tmp_path, "--skip-realtime").skip_realtime
    for argv in (("--rt-duration", "3"), ("-b", "250000")):
        _refused(capsys, ["experiment", "paper", "--skip-realtime", *argv],
                 "--skip-realtime runs none")


def _check_experiment_bus(flag):
    """python-can's option reaches the fields every real-time run of the experiment gets."""
    argv, field, value = BUS_ARGV[flag]
    return _check_experiment(flag, argv, "rt_extra", {field: value})


def _check_sweep_heatmap(tmp_path, capsys):
    """--heatmap X,Y picks the heatmap's axes (else the first two with several values); axes
    not in the grid, or --no-figures beside it, are refused in one line."""
    spec = read_sweep(_write(tmp_path, "s.toml", SWEEP), run_options())
    assert heatmap_axes(spec, None) == ("road", "speed")
    assert heatmap_axes(spec, "speed,road") == ("speed", "road")
    sweep = ["sweep", tmp_path / "s.toml", "--out", tmp_path / "sw"]
    _refused(capsys, [*sweep, "--heatmap", "speed,gravity"], "--heatmap takes two grid axes")
    _refused(capsys, [*sweep, "--heatmap", "speed,road", "--no-figures"], "--no-figures")
    assert not (tmp_path / "sw").exists()


def _check_sweep_metric(tmp_path, capsys):
    """--metric is one of the table's metrics (the heatmap's column); with --no-figures
    there is no heatmap, refused in one line."""
    assert _args("sweep", "f.toml", "--out", "o", "--metric", "sws_rms").metric == "sws_rms"
    _write(tmp_path, "s.toml", SWEEP)
    sweep = ["sweep", tmp_path / "s.toml", "--out", tmp_path / "sw"]
    _refused(capsys, [*sweep, "--metric", "speed"], "--metric: invalid choice")
    _refused(capsys, [*sweep, "--metric", "sws_rms", "--no-figures"], "--no-figures")
    assert not (tmp_path / "sw").exists()


def _check_replay_bus(flag):
    """The bus option reaches an external replay's bus; in-process (no bus) it is refused."""
    def check(tmp_path, capsys):
        argv, field, value = BUS_ARGV[flag]
        bus = CanBusOptions.from_namespace(_args("replay", tmp_path, "--ecu", "external",
                                                 *argv))
        assert RunConfig.bus_fields(bus)[field] == value, bus
        _refused(capsys, ["replay", tmp_path, *argv], "the bus options apply to --ecu external")
    return check


def _check_no_rt_setup(tmp_path, capsys):
    """--no-rt-setup is for an external replay (it sends in real time); in-process it is
    refused in one line."""
    assert _args("replay", tmp_path, "--ecu", "external", "--no-rt-setup").no_rt_setup
    _refused(capsys, ["replay", tmp_path, "--no-rt-setup"], "--no-rt-setup applies to --ecu "
                                                            "external")


#: ThirdPartyCar's mapping with the three outputs estimated sensors read, no velocities
MAP_MEASURED = '[inputs]\nzr = "RoadHeight"\n[outputs]\nbody_acc = "BodyAcceleration"\n' \
               'wheel_acc = "WheelAcceleration"\n' \
               'susp_defl = { name = "DeflectionMM", unit = "mm" }\n'
SWEEP = '[grid]\ncontroller = ["passive", "mixed"]\nroad = ["bump", "iso8608"]\n' \
        'speed = [10.0, 20.0]\n[fixed]\nduration = 0.05\n'

OTHERS.update({
    "hil-run check --debug": Raises(("check", "/nonexistent-system.toml"), ConfigError),
    "hil-run vcan-setup --debug": Raises(("vcan-setup", "--channel", "a/b"), ConfigError),
    "hil-run characterize --debug": Raises(("characterize", "/nonexistent/rig",
                                            "--current-step", "0"), ConfigError),
    "hil-run experiment --debug": Raises(("experiment", "paper", "--rt-duration", "0"),
                                         ConfigError),
    "hil-run check --quiet": Shown(_check_quiet),
    "hil-run check --sensors": Shown(_check_sensors),
    "hil-run vcan-setup --channel": Shown(_check_vcan_channel),
    "hil-run characterize --amplitude": Shown(_check_rig("--amplitude", "0.02", "amplitude",
                                                         0.02)),
    "hil-run characterize --freq": Shown(_check_rig("--freq", "1.5", "frequency", 1.5)),
    "hil-run characterize --settle-cycles": Shown(_check_rig("--settle-cycles", "3",
                                                             "settle_cycles", 3)),
    "hil-run characterize --dt": Shown(_check_rig("--dt", "0.0005", "dt", 0.0005)),
    "hil-run characterize --i-max": Shown(_check_rig_currents),
    "hil-run experiment --out": Shown(_check_experiment("--out", (), "out", "{out}/p")),
    "hil-run experiment --rt-duration": Shown(_check_experiment(
        "--rt-duration", ("--rt-duration", "3"), "rt_duration", 3.0)),
    "hil-run experiment --c-duration": Shown(_check_experiment(
        "--c-duration", ("--c-duration", "30"), "c_duration", 30.0)),
    "hil-run experiment --quick": Shown(_check_quick),
    "hil-run experiment --skip-realtime": Shown(_check_skip_realtime),
    "hil-run experiment --skip-fig4": Shown(_check_experiment(
        "--skip-fig4", ("--skip-fig4",), "skip_fig4", True, paper_only=True)),
    "hil-run experiment --skip-mr-rig": Shown(_check_experiment(
        "--skip-mr-rig", ("--skip-mr-rig",), "skip_mr_rig", True, paper_only=True)),
    "hil-run experiment --seed": Shown(_check_experiment("--seed", ("--seed", "7"), "seed", 7)),
    "hil-run experiment --processes": Shown(_check_experiment(
        "--processes", ("--processes", "1"), "processes", 1, paper_only=True)),
    "hil-run experiment --publish": Shown(_check_experiment(
        "--publish", ("--publish", "{tmp}/docs"), "publish", "{out}/docs",
        paper_only=True)),
    **{f"hil-run experiment {flag}": Shown(_check_experiment_bus(flag)) for flag in BUS_ARGV},
    "hil-run sweep --heatmap": Shown(_check_sweep_heatmap),
    "hil-run sweep --metric": Shown(_check_sweep_metric),
    **{f"hil-run replay {flag}": Shown(_check_replay_bus(flag))
       for flag in ("--bitrate", "--fd", "--data-bitrate", "--timing")},
    "hil-run replay --no-rt-setup": Shown(_check_no_rt_setup),
})


def _options(prog: str, parser: argparse.ArgumentParser):
    """("prog [subcommand]", longest flag) of every option of ``parser`` and its
    subparsers, help left out."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _options(f"{prog} {name}", sub)
        elif action.option_strings and not isinstance(action, argparse._HelpAction):
            yield prog, max(action.option_strings, key=len)


def every_option() -> set[str]:
    """Every option of the four commands, as "prog [subcommand] --flag" (each of hil-run's
    subcommands loaded in turn: hil-run loads only the one it runs)."""
    parsers = (("hil-run", hil_run_parser([])),
               *(("hil-run", hil_run_parser([c.name])) for c in SUBCOMMANDS),
               ("ecu-run", ecu_run_parser()), ("can-trace", can_trace_parser()),
               ("plant-fmu", plant_fmu_parser()))
    return {f"{prog} {flag}" for name, parser in parsers for prog, flag in _options(name, parser)}


def table() -> dict[str, object]:
    return {**{f"hil-run {flag}": check for flag, check in HIL_RUN.items()}, **OTHERS}


def test_the_table_names_every_option_of_every_parser_and_no_other():
    options, named = every_option(), set(table())
    assert not options - named, f"options with no entry in the table: {sorted(options - named)}"
    assert not named - options, f"entries of no option: {sorted(named - options)}"


def _fill(args, tmp_path: Path, out: Path) -> list[str]:
    road = _road_file(tmp_path) if any("{road_file}" in a for a in args) else None
    return [a.format(road_file=road, tmp=tmp_path, out=out) for a in args]


def _filled(value, tmp_path: Path, out: Path):
    if isinstance(value, str):
        return value.format(road_file=tmp_path / "road.csv", out=out)
    if isinstance(value, dict):
        return {k: _filled(v, tmp_path, out) for k, v in value.items()}
    return value


def _matches(recorded, expected) -> bool:
    """``recorded`` is ``expected``: numbers to rounding, tables by the keys expected."""
    if isinstance(expected, dict):
        return isinstance(recorded, dict) and all(
            k in recorded and _matches(recorded[k], v) for k, v in expected.items())
    if isinstance(expected, float):
        return recorded == pytest.approx(expected, rel=1e-12)
    return recorded == expected


def _hil(argv, capsys):
    code = hil_run([str(a) for a in argv])
    captured = capsys.readouterr()
    return code, captured.err


@pytest.mark.parametrize("flag", [f for f, c in HIL_RUN.items() if isinstance(c, Recorded)])
def test_an_option_of_a_run_is_recorded_and_applied(flag, tmp_path, capsys):
    check = HIL_RUN[flag]
    out = tmp_path / "run"
    if flag == "--overwrite":
        out.mkdir()
        (out / "old.txt").write_text("another run's file")
    code, err = _hil([*BASE, "--out", out, *_fill(check.argv, tmp_path, out)], capsys)
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    recorded = summary["config"][check.section][check.field]
    assert _matches(recorded, _filled(check.value, tmp_path, out)), recorded
    if check.effect is not None:
        check.effect(out, summary)


@pytest.mark.parametrize("flag", [f for f, c in HIL_RUN.items() if isinstance(c, Refused)])
def test_an_option_that_does_not_apply_is_refused_in_one_line(flag, tmp_path, capsys):
    check = HIL_RUN[flag]
    out = tmp_path / "run"
    code, err = _hil(["--duration", "0.05", "--out", out, *check.argv], capsys)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("hil-run: error: "), err
    assert check.words in lines[0], lines[0]
    assert not out.exists()  # nothing made


@pytest.mark.parametrize("flag", [f for f, c in HIL_RUN.items()
                                  if isinstance(c, RealtimeOnly)])
def test_a_real_time_option_is_refused_offline_and_recorded_in_real_time(flag, tmp_path,
                                                                           capsys):
    check = HIL_RUN[flag]
    out = tmp_path / "run"
    code, err = _hil([*BASE, "--out", out, *check.argv], capsys)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("hil-run: error: "), err
    assert flag in lines[0] and "real-time run" in lines[0], lines[0]
    assert not out.exists()
    config = config_from_args(hil_run_parser().parse_args(list(check.argv)))
    recorded = config.by_section()[check.section][check.field]
    assert _matches(recorded, check.value), recorded


@pytest.mark.parametrize("option", [o for o, c in table().items() if isinstance(c, Raises)])
def test_debug_shows_the_error_itself(option):
    check = table()[option]
    with pytest.raises(check.error):
        hil_run([*check.argv, "--debug"])


@pytest.mark.parametrize("option", [
    pytest.param(o, marks=pytest.mark.xfail(strict=True, reason="no test gives it yet"))
    if c is GAP else o for o, c in table().items() if isinstance(c, Covered) or c is GAP])
def test_an_option_shown_elsewhere_is_given_by_that_test(option):
    check = table()[option]
    assert isinstance(check, Covered), f"{option}: no test shows its effect yet"
    flag = option.split()[-1]
    text = (REPO / check.test).read_text()
    if check.mention is not None:
        assert check.mention in text, (option, check)
        return
    assert f'"{flag}"' in text or f"'{flag}'" in text or f"{flag} " in text, (option, check)


def test_overwrite_without_a_folder_given_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, err = _hil([*BASE, "--overwrite"], capsys)
    assert code == 2 and err.count("\n") == 1 and "--overwrite applies to the folder" in err
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize("argv, words", [
    (("-b", "125000", "--rate", "5000"), "bus load 1082.2 % of 125 kbit/s"),
    (("--dbc", "/etc/hostname"), "does not parse"),
    (("-i", "pcan", "-c", "PCAN_USBBUS1"), "cannot open the CAN bus pcan PCAN_USBBUS1"),
])
def test_checks_that_need_no_run_come_before_the_baseline_and_the_folder(argv, words,
                                                                        tmp_path, capsys):
    """A real-time run's bus load at its bit rate (1 kHz frames at 5 kHz on 125 kbit/s), an
    unreadable CAN database and an interface without its library (python-can's pcan without
    PCAN-Basic) end the run before the passive baseline and the folder: no failed folder."""
    out = tmp_path / "run"
    code, err = _hil(["--duration", "0.01", "--quiet", "--out", out, *argv], capsys)
    *before, line = err.strip().splitlines()
    assert code == 2 and line.startswith("hil-run: error: ") and words in line, err
    # python-can's pcan module logs a line of its own when it is imported (not the bench's)
    assert all(b.startswith("uptime library not available") for b in before), err
    assert not out.exists()


@pytest.mark.parametrize("option", [o for o, c in table().items() if isinstance(c, Shown)])
def test_a_subcommand_option_is_shown_in_its_settings_or_refused(option, tmp_path, capsys):
    table()[option].check(tmp_path, capsys)


# --- ecu-run and can-trace: the tests of their checks (kinds above: EcuShown, ShownBy) ----

#: python-can's in-process bus for the ECU node of a unit-level check (no other process)
ECU_BUS = EcuShown.bus


def _ecu_files(tmp: Path) -> dict[str, Path]:
    """A coefficient file (the shipped one with i_max 2 A), a DBC (the shipped one with
    EcuStatus at 0x302) and a SecOC key file (owner-only), for ``{coefficients}``,
    ``{dbc}``, ``{key}``."""
    coefficients = json.loads((REPO / "ecu/data/mr_coefficients.json").read_text())
    files = {"coefficients": tmp / "coefficients.json", "dbc": tmp / "other.dbc",
             "key": tmp / "secoc.key"}
    files["coefficients"].write_text(json.dumps({**coefficients, "i_max": 2.0}))
    dbc = (REPO / "can_protocol/suspension.dbc").read_text()
    assert dbc.count("BO_ 768 EcuStatus:") == 1
    files["dbc"].write_text(dbc.replace("BO_ 768 EcuStatus:", "BO_ 770 EcuStatus:")
                            .replace(" 768 ", " 770 "))
    files["key"].write_text("000102030405060708090A0B0C0D0E0F\n")
    files["key"].chmod(0o600)
    return files


def _ecu_argv(argv, tmp: Path, bus=ECU_BUS) -> list[str]:
    files = {k: str(v) for k, v in _ecu_files(tmp).items()}
    return [*bus, *(a.format(tmp=tmp, **files) for a in argv)]


def _at(record: dict, key: tuple[str, ...]):
    for k in key:
        record = record[k]
    return record


@pytest.mark.parametrize("flag", [f for f, c in ECU_RUN.items() if isinstance(c, EcuShown)])
def test_an_ecu_run_option_lands_in_the_node_and_its_summary(flag, tmp_path):
    check = ECU_RUN[flag]
    args = ecu_run_parser().parse_args(_ecu_argv(check.argv, tmp_path, check.bus))
    setup = setup_from_args(args)
    bus = can.Bus(ECU_BUS[3], interface="virtual")  # takes the FD frames of --secoc too
    try:
        node = EcuNode(bus, setup.codec, setup.core, setup.config, secoc=setup.secoc)
        summary = json.loads(json.dumps(run_summary(node, setup, args)))  # as the file has it
    finally:
        bus.shutdown()
    files = {k: str(v) for k, v in _ecu_files(tmp_path).items()}
    expected = check.value.format(**files) if isinstance(check.value, str) else check.value
    assert _matches(_at(summary, check.key), expected), _at(summary, check.key)
    if check.effect is not None:
        check.effect(node, setup)


@pytest.mark.parametrize("flag, bad", [(f, b) for f, c in ECU_RUN.items()
                                       if isinstance(c, EcuShown) for b in c.bad])
def test_a_bad_ecu_run_value_is_refused_in_one_line(flag, bad, tmp_path, capsys):
    argv, words = bad
    try:
        code = ecu_run(_ecu_argv(argv, tmp_path, ECU_RUN[flag].bus))  # before any bus
    except SystemExit as exc:  # a usage error of the parser
        code = exc.code
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("ecu-run: error: "), lines
    assert words in lines[0], lines[0]


def test_ecu_run_writes_the_options_it_ran_with_into_its_summary(tmp_path, capsys):
    """A whole ``ecu-run`` in this process on the virtual bus, stopped by SIGTERM as the
    bench stops it: its --summary file holds the options given."""
    summary_file = tmp_path / "ecu_summary.json"
    argv = _ecu_argv(("--sensors", "ideal", "--period-ms", "4", "--compute-delay-ms", "1",
                      "--failsafe-period-ms", "7", "--receive-spin-us", "30",
                      "--vehicle", "ms=300", "--dbc", "{dbc}",
                      "--summary", str(summary_file)), tmp_path)
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    timer = threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGTERM))
    timer.start()
    try:
        assert ecu_run(argv) == 0
    finally:
        timer.cancel()
        for s, handler in handlers.items():
            signal.signal(s, handler)
    assert "ecu-run: ready on virtual every-option" in capsys.readouterr().out
    summary = json.loads(summary_file.read_text())
    assert summary["sensors"] == "ideal" and summary["parameters"]["vehicle"]["ms"] == 300.0
    assert summary["timing"]["period_s"] == pytest.approx(0.004, rel=1e-12)
    assert summary["timing"]["compute_delay_s"] == pytest.approx(0.001, rel=1e-12)
    assert summary["options"]["failsafe_period_s"] == pytest.approx(0.007, rel=1e-12)
    assert summary["options"]["receive_spin_s"] == 0.0  # own period: not event-driven
    assert summary["options"]["dbc"] == str(tmp_path / "other.dbc")
    assert summary["bus"]["interface"] == "virtual"


def test_ecu_run_debug_raises_the_error_itself(tmp_path, capsys):
    assert ecu_run([*ECU_BUS, "--vehicle", "mass=1"]) == 2  # without it: one line
    assert capsys.readouterr().err.startswith("ecu-run: error: unknown vehicle parameter")
    with pytest.raises(ParameterError):
        ecu_run([*ECU_BUS, "--vehicle", "mass=1", "--debug"])


def _trace(tmp: Path) -> Path:
    """Two EcuStatus-sized frames at 0x302 10 ms apart (candump -L)."""
    path = tmp / "trace.log"
    path.write_text("(1.000000) can0 302#0011223344556677\n"
                    "(1.010000) can0 302#0011223344556677\n")
    return path


def test_can_trace_reads_the_dbc_given_or_refuses_it_in_one_line(tmp_path, capsys):
    log = str(_trace(tmp_path))
    assert can_trace(["stats", log, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["302"]["name"] is None  # not in the shipped
    dbc = str(_ecu_files(tmp_path)["dbc"])
    assert can_trace(["--dbc", dbc, "stats", log, "--json"]) == 0
    stats = json.loads(capsys.readouterr().out)["302"]
    assert stats["name"] == "EcuStatus" and stats["nominal_cycle"] == pytest.approx(0.1)
    for bad, words in (("/etc/hostname", "DBC file '/etc/hostname' does not parse"),
                       (str(tmp_path / "none.dbc"), "none.dbc': No such file or directory")):
        assert can_trace(["--dbc", bad, "stats", log]) == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("can-trace: error: "), lines
        assert words in lines[0], lines[0]


def test_can_trace_debug_raises_the_error_itself(tmp_path, capsys):
    log = str(_trace(tmp_path))
    with pytest.raises(CanProtocolError):
        can_trace(["--debug", "--dbc", "/etc/hostname", "stats", log])
    with pytest.raises(SystemExit) as exc:  # a usage error: one line, with or without it
        can_trace(["--debug", "stats"])
    err = capsys.readouterr().err.strip().splitlines()
    assert exc.value.code == 2 and len(err) == 1 and err[0].startswith("can-trace stats: error:")


def test_a_check_shown_by_a_test_names_a_test_of_this_file():
    for option, check in table().items():
        if isinstance(check, ShownBy):
            assert callable(globals().get(check.test)), (option, check.test)
