"""The sweep file: every problem is one line naming the table and key, before any run starts;
a good file expands to every combination of its grid."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from sweep_helpers import run_cli, write

from hil.cli import main
from hil.cli.sweep import CommandLineRuns, run_options
from sweep.spec import read_sweep

BAD = [  # (file text, words the one-line error must hold)
    ('[grid]\nspeeed = [10.0]\n', ["[grid] speeed", "not an option", "did you mean speed"]),
    ('[grid]\nspeed = []\n', ["[grid] speed", "empty list"]),
    ('[fixed]\nspeed = "fast"\n', ["[fixed] speed", "must be a number", "'fast'"]),
    ('[grid]\nseed = [0, 1.5]\n', ["[grid] seed", "must be an integer", "1.5"]),
    ('[grid]\nspeed = 10.0\n', ["[grid] speed", "a grid axis is a list"]),
    ('[fixed]\ndamper = "mrr"\n', ["[fixed] damper", "'mrr' is not one of", "passive, ideal, mr"]),
    ('[grids]\nspeed = [10.0]\n', ["[grids]", "unknown table"]),
    ('[grid]\nspeed = [10.0, 20.0]\n[fixed]\nspeed = 5.0\n', ["[grid] speed", "[fixed]"]),
    ('[grid]\nspeed = [10, 10.0]\n', ["[grid] speed", "10.0 appears twice"]),
    ('[set]\nc_maxx = [3000.0, 3500.0]\n', ["c_maxx=3000.0", "--set c_maxx",
                                            "no variable 'c_maxx'", "did you mean c_max"]),
    ('[set]\nc_max = [{ a = 1 }]\n', ["[set] c_max", "a value is a number"]),
    ('[set]\nms = [317.5, -1.0]\n', ["ms=-1.0", "ms = -1 rejected"]),  # the FMU says so
    ('[law]\nfoo = [1.0, 2.0]\n', ["foo=1.0", "control law 'mixed' has no option 'foo'"]),
    ('[grid]\ncontroller = ["skyhook"]\n[law]\nc_sky = [2000.0, -1.0]\n',
     ["c_sky=-1.0", "c_sky must be a finite number > 0"]),
    ('[law]\nspeed = 1.0\n', ["[law] speed", "also a run option"]),
    ('[set]\nx = 1.0\n[law]\nx = [1.0, 2.0]\n', ["[law] x", "in another table"]),
    ('[fixed]\ndrop = 0.1\n', ["[fixed] drop", "not an option of an offline run"]),
    ('[fixed]\nout = "elsewhere"\n', ["[fixed] out", "not an option of an offline run"]),
    ('[grid]\ncontroller = ["mixed", "fuzzy"]\n', ["controller='fuzzy'",
                                                  "unknown --controller 'fuzzy'"]),
    ('[grid]\nseed = [0, -1]\n', ["seed=-1", "--seed must be >= 0"]),
    ('[grid]\nroad = ["bump", "cobbles"]\n', ["road='cobbles'", "unknown --road 'cobbles'"]),
    ('[fixed]\nfmu = "nope.fmu"\n', ["bad.toml: the run", "fmu: cannot read", "nope.fmu"]),
    ('[fixed]\nfmu = "sys.toml"\n', ["fmu:", "sys.toml' is a system of FMUs"]),
    ('[grid]\ncontroller = ["mixed"\n', ["sweep file", "is not valid TOML"]),
]


@pytest.mark.parametrize(("text", "words"), BAD, ids=[b[1][0] for b in BAD])
def test_a_bad_sweep_file_is_one_line_naming_the_key_before_any_run(tmp_path, capsys, text,
                                                                     words):
    path = write(tmp_path, "bad.toml", text)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out)]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert err.startswith("hil-run: error: ") and "\n" not in err, err
    for word in words:
        assert word in err, err
    assert "Dask" not in captured.out and not out.exists()  # no cluster, no folder, no run


def test_the_real_command_refuses_a_bad_file_at_once(tmp_path):
    path = write(tmp_path, "bad.toml", '[grid]\nspeed = [10.0]\nsensor = ["ideal"]\n')
    t0 = time.monotonic()
    done = run_cli(["sweep", str(path), "--out", str(tmp_path / "out")], tmp_path, timeout=60)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f"hil-run: error: {path}: [grid] sensor: not an option of an offline run; did you "
        f"mean sensors? (options: {', '.join(run_options())})"]
    assert time.monotonic() - t0 < 30  # it did not wait for a cluster
    assert not (tmp_path / "out").exists()


def test_the_sweep_takes_every_option_of_an_offline_run_and_no_other():
    assert set(run_options()) == {
        "road", "road_class", "road_file", "speed", "duration", "seed", "height", "length",
        "freq", "amplitude", "noise", "controller", "damper", "sensors", "fmu", "map",
        "coefficients", "fmi", "rate", "compare", "sensor_model", "ecu_delay_ms",
        "ecu_period_ms"}


def test_the_grid_expands_to_every_combination_last_axis_fastest(tmp_path):
    path = write(tmp_path, "s.toml", '[grid]\ncontroller = ["passive", "mixed"]\n'
                 'speed = [10, 20]\n[fixed]\nroad = "bump"\nroad_file = "roads/r.csv"\n'
                 '[set]\nc_max = [3000.0, 3500.0, 4000.0]\nc_min = 1100.0\n')
    spec = read_sweep(path, run_options())
    points = spec.points()
    assert spec.axes == ["controller", "speed", "c_max"] and spec.size == len(points) == 12
    assert [p.axes["c_max"] for p in points[:3]] == [3000.0, 3500.0, 4000.0]
    assert [p.axes["controller"] for p in points[::6]] == ["passive", "mixed"]
    assert points[4].axes == {"controller": "passive", "speed": 20.0, "c_max": 3500.0}
    assert points[4].named == {"set": {"c_min": 1100.0, "c_max": 3500.0}, "law": {}}
    assert isinstance(points[0].options["speed"], float)  # an integer for a float option
    assert points[0].options["road_file"] == str(tmp_path / "roads" / "r.csv")  # file-relative


def test_a_run_point_is_the_command_line_run_of_the_same_options(tmp_path):
    path = write(tmp_path, "s.toml", '[grid]\nroad_class = ["B", "D"]\n[fixed]\n'
                 'road = "iso8608"\nmap = "m.toml"\nrate = 2000.0\n[set]\nc_max = 3000\n'
                 'flag = true\n[law]\nalpha = [5.0]\n')
    point = read_sweep(path, run_options()).points()[1]
    argv, config = CommandLineRuns()(point)
    assert argv == ["--offline", "--road", "iso8608", "--map", str(Path(tmp_path, "m.toml")),
                    "--rate", "2000.0", "--road-class", "D", "--compare", "none",
                    "--set", "c_max=3000", "--set", "flag=1", "--law-option", "alpha=5.0"]
    assert config.law_options == {"alpha": 5.0}
    assert (config.offline, config.road, config.road_options["road_class"], config.rate_hz,
            config.mapping, config.compare) == (True, "iso8608", "D", 2000.0,
                                                tmp_path / "m.toml", None)
    assert config.set_values == {"c_max": 3000, "flag": 1}
