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
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from can_protocol.trace_cli import build_parser as can_trace_parser
from ecu.cli import build_parser as ecu_run_parser
from hil.cli import SUBCOMMANDS
from hil.cli import build_parser as hil_run_parser
from hil.cli import main as hil_run
from hil.cli.run import config_from_args
from hil.errors import ConfigError, HilError
from plant_fmu.cli import _parser as plant_fmu_parser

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

#: The other commands and subcommands: "prog --flag" -> the test that shows its effect, or
#: GAP. (The first version of the walker: these move to checks of their own here.)
OTHERS = {
    "hil-run check --debug": GAP, "hil-run vcan-setup --debug": GAP,
    "hil-run characterize --debug": GAP, "hil-run experiment --debug": GAP,
    "hil-run sweep --debug": Raises(("sweep", "/proc/version", "--out", "/nonexistent/sw"),
                                    HilError),
    "hil-run replay --debug": Raises(("replay", "/nonexistent-run"), HilError),
    "hil-run recover --debug": Raises(("recover", "/nonexistent-run"), HilError),
    "hil-run recover --force": Covered("tests/hil/test_stops.py"),
    "hil-run check --map": Covered("tests/hil/test_third_party_check.py"),
    "hil-run check --controller": Covered("tests/hil/test_third_party_check.py"),
    "hil-run check --sensors": GAP,
    "hil-run check --damper": Covered("tests/hil/test_third_party_check.py"),
    "hil-run check --quiet": GAP,
    "hil-run vcan-setup --channel": GAP,
    "hil-run characterize --amplitude": GAP, "hil-run characterize --freq": GAP,
    "hil-run characterize --cycles": Covered("tests/hil/test_honest_plants.py"),
    "hil-run characterize --settle-cycles": GAP, "hil-run characterize --dt": GAP,
    "hil-run characterize --current-step": Covered("tests/hil/test_honest_plants.py"),
    "hil-run characterize --i-max": GAP,
    "hil-run characterize --fmi-version": Covered("tests/ecu/test_mr_rig_fit.py"),
    "hil-run characterize --fmu": Covered("tests/hil/test_honest_plants.py"),
    "hil-run characterize --coefficients": Covered("tests/hil/test_honest_plants.py"),
    "hil-run characterize --no-plots": Covered("tests/hil/test_honest_plants.py"),
    "hil-run experiment --out": GAP,
    "hil-run experiment --rt-duration": GAP, "hil-run experiment --c-duration": GAP,
    "hil-run experiment --quick": GAP,
    "hil-run experiment --skip-realtime": GAP,
    "hil-run experiment --skip-fig4": GAP, "hil-run experiment --skip-mr-rig": GAP,
    "hil-run experiment --seed": GAP, "hil-run experiment --processes": GAP,
    "hil-run experiment --publish": GAP,
    **{f"hil-run experiment {flag}": GAP  # handed to its real-time runs (RunConfig.bus_fields)
       for flag in ("--channel", "--interface", "--bitrate", "--fd", "--data-bitrate",
                    "--timing", "--bus-kwargs")},
    # an external replay over --bus-kwargs port=P on both sides, recorded in replay.json
    **{f"hil-run replay {flag}": Covered("tests/hil/test_replay.py")
       for flag in ("--channel", "--interface", "--bus-kwargs")},
    **{f"hil-run replay {flag}": GAP for flag in ("--bitrate", "--fd", "--data-bitrate",
                                                  "--timing")},
    "hil-run sweep --out": Covered("tests/sweep/test_sweep_runs.py"),
    "hil-run sweep --workers": Covered("tests/sweep/test_sweep_runs.py"),
    "hil-run sweep --scheduler": Covered("tests/sweep/test_sweep_runs.py"),
    "hil-run sweep --keep-runs": Covered("tests/sweep/test_sweep_runs.py"),
    "hil-run sweep --heatmap": GAP, "hil-run sweep --metric": GAP,
    "hil-run sweep --no-figures": Covered("tests/sweep/test_sweep_runs.py"),
    "hil-run replay --ecu": Covered("tests/hil/test_replay.py"),
    "hil-run replay --controller": Covered("tests/hil/test_replay.py"),
    "hil-run replay --tolerance": Covered("tests/hil/test_replay.py"),
    "hil-run replay --trace": Covered("tests/hil/test_replay.py"),
    "hil-run replay --out": Covered("tests/hil/test_replay.py"),
    "hil-run replay --overwrite": Covered("tests/hil/test_replay.py"),
    "hil-run replay --no-rt-setup": GAP,
    **{f"ecu-run {flag}": Covered("tests/ecu/test_node_process.py")
       for flag in ("--channel", "--interface", "--bus-kwargs")},
    # refused in one line where udp_multicast cannot take them (a real ecu-run process)
    **{f"ecu-run {flag}": Covered("tests/hil/test_bus_options_run.py")
       for flag in ("--bitrate", "--data-bitrate", "--timing")},
    "ecu-run --fd": Covered("tests/hil/test_bus_options_run.py"),
    "ecu-run --controller": Covered("tests/ecu/test_node_process.py"),
    "ecu-run --sensors": GAP,
    "ecu-run --rate": Covered("tests/ecu/test_node_process.py"),
    "ecu-run --compute-delay-ms": GAP, "ecu-run --period-ms": GAP, "ecu-run --vehicle": GAP,
    "ecu-run --law-option": GAP,
    "ecu-run --failsafe-current": Covered("tests/ecu/test_node_process.py"),
    "ecu-run --watchdog-ms": Covered("tests/ecu/test_node_process.py"),
    "ecu-run --failsafe-period-ms": GAP,
    "ecu-run --coefficients": GAP, "ecu-run --dbc": GAP,
    "ecu-run --secoc": GAP,
    "ecu-run --secoc-readable-key-ok": Covered("tests/hil/test_secret_key.py",
                                               "READABLE_KEY_OPTION"),
    "ecu-run --no-mr-model": Covered("tests/ecu/test_node_process.py"),
    "ecu-run --realtime": GAP,
    "ecu-run --receive-spin-us": GAP,
    "ecu-run --summary": Covered("tests/ecu/test_node_process.py"),
    "ecu-run --debug": GAP,
    "can-trace --dbc": GAP, "can-trace --debug": GAP,
    "can-trace --secoc": Covered("tests/hil/test_secret_key.py"),
    "can-trace --secoc-readable-key-ok": Covered("tests/hil/test_secret_key.py",
                                                 "READABLE_KEY_OPTION"),
    "can-trace decode --csv": Covered("tests/can_protocol/test_can_trace.py"),
    "can-trace stats --json": Covered("tests/bench/test_smoke.py"),
    "can-trace plot --output": Covered("tests/can_protocol/test_can_trace.py", '"-o"'),
    "plant-fmu path --model": Covered("tests/plant_fmu/test_build.py"),
    "plant-fmu path --fmi": Covered("tests/plant_fmu/test_build.py"),
}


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
