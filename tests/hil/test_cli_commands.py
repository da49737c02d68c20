"""``hil-run``'s command registry: each subcommand's module is loaded only when it runs, so
``hil-run --help`` and a run's parsing load none of them (nor dask, the paper or the rig);
the table's names are the modules' own, and each subcommand still parses as before."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from hil.cli import MAIN_RUN, SUBCOMMANDS, build_parser

REPO = Path(__file__).resolve().parents[2]
#: Modules a subcommand or the run brings and --help must not load: the run (the plant and
#: fmpy, the loop compiled or not, the sensors, scipy), the studies and their libraries.
HEAVY = ("hil.run", "hil.check", "paper", "mr_rig", "sweep", "dask", "distributed",
         "matplotlib", "fmpy", "scipy", "native_lib", "hil.plant.factory", "hil.plant.fmu",
         "hil.loop.tick", "hil.loop.compiled", "hil.loop.realtime", "hil.sensors",
         "hil.cli.bench", *(c.module for c in SUBCOMMANDS))

PROBE = """
import sys
from hil.cli import main
try:
    main(sys.argv[1:])
except SystemExit as stop:
    print("exit", stop.code)
print(" ".join(sorted(m for m in sys.modules if m.split(".")[0] in
                      ("hil", "paper", "mr_rig", "sweep", "dask", "distributed", "matplotlib",
                       "fmpy", "scipy", "native_lib"))))
"""


def _loaded_after(*argv: str) -> tuple[str, set[str]]:
    """The output of ``hil-run ARGV`` in a fresh process, and the modules it had loaded."""
    res = subprocess.run([sys.executable, "-c", PROBE, *argv], capture_output=True, text=True,
                         timeout=120, cwd=REPO, env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert res.returncode == 0, res.stderr[-2000:]
    *text, modules = res.stdout.strip().splitlines()
    return "\n".join(text), set(modules.split())


def _heavy(modules: set[str]) -> list[str]:
    return sorted(m for m in modules if any(m == h or m.startswith(f"{h}.") for h in HEAVY))


def test_help_lists_every_subcommand_without_loading_any():
    text, modules = _loaded_after("--help")
    assert "exit 0" in text
    for command in SUBCOMMANDS:
        assert f"    {command.name} " in text and command.help.split()[0] in text
    assert "--road ROAD" in text
    assert _heavy(modules) == []
    assert "hil.cli.run" in modules  # the run's options are in --help


def test_a_subcommand_loads_its_own_module_only():
    text, modules = _loaded_after("vcan-setup", "--help")
    assert "exit 0" in text and "--channel" in text
    assert _heavy(modules) == ["hil.cli.vcan_setup"]


def test_a_bad_subcommand_is_one_line_naming_the_choices():
    res = subprocess.run([sys.executable, "-m", "hil.cli", "chek"], capture_output=True,
                         text=True, timeout=120, cwd=REPO,
                         env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1 and "invalid choice: 'chek'" in res.stderr
    assert all(f"'{c.name}'" in res.stderr for c in SUBCOMMANDS)


@pytest.mark.parametrize("command", SUBCOMMANDS, ids=lambda c: c.name)
def test_the_table_names_each_module_by_its_own_name(command):
    module = command.load()
    assert command.name == module.NAME
    assert callable(module.add_subparser)


def test_the_main_run_parses_as_before_and_runs_through_the_registry():
    argv = ["--road", "bump", "--offline", "--drop", "0.1", "--interface", "virtual"]
    args = build_parser(argv).parse_args(argv)
    assert (args.command, args.road, args.offline, args.drop, args.interface) == (
        None, "bump", True, 0.1, "virtual")
    assert args.func.__name__ == "_main_run"
    assert callable(MAIN_RUN.load().main)


def test_options_before_a_subcommand_and_its_own_after_it():
    argv = ["check", "car.fmu", "--map", "car.toml", "--quiet"]
    args = build_parser(argv).parse_args(argv)
    assert (args.command, args.fmu, args.mapping, args.quiet) == (
        "check", Path("car.fmu"), Path("car.toml"), True)
    assert args.func is next(c for c in SUBCOMMANDS if c.name == "check").load().run
