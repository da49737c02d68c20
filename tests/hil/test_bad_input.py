"""Bad input: each a one-line error naming the thing and the fix, exit code 2, no traceback."""

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import plant_fmu
import rt_process as rt_setup

REPO = Path(__file__).resolve().parents[2]


def _hil(args, tmp_path, timeout=90):
    res = subprocess.run([sys.executable, "-m", "hil.cli", *args, "--out", str(tmp_path / "o")],
                         capture_output=True, text=True, timeout=timeout, cwd=REPO,
                         env=dict(os.environ, PYTHONPATH=str(REPO)))
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2, res.stderr[-3000:]
    assert len(lines) == 1 and lines[0].startswith("hil-run: error:"), res.stderr[-3000:]
    assert "Traceback" not in res.stderr
    return lines[0]


def test_corrupt_fmu(tmp_path):
    bad = tmp_path / "bad.fmu"
    bad.write_bytes(os.urandom(2000))
    assert "not an FMU" in _hil(["--fmu", str(bad), "--offline"], tmp_path)


def test_fmu_without_a_binary_for_this_platform(tmp_path):
    src = plant_fmu.fmu_path("quarter_car", 2)
    stripped = tmp_path / "nobinary.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(stripped, "w") as zout:
        for item in zin.infolist():
            if not item.filename.startswith("binaries/"):
                zout.writestr(item, zin.read(item.filename))
    line = _hil(["--fmu", str(stripped), "--offline"], tmp_path)
    assert "no binary for this platform" in line


@pytest.mark.parametrize("content, words", [
    ("time,foo\n0,1\n1,2\n", "column"),
    ("t,z\n0,0\n2,0.01\n1,0.02\n", "does not increase"),
    ("t,z\n0,0\n1,nan\n2,0\n", "NaN"),
])
def test_bad_road_csv(tmp_path, content, words):
    csv = tmp_path / "road.csv"
    csv.write_text(content)
    line = _hil(["--road", "csv", "--road-file", str(csv), "--offline"], tmp_path)
    assert "road.csv" in line and words.lower() in line.lower()


def test_socketcan_channel_that_does_not_exist(tmp_path):
    line = _hil(["--interface", "socketcan", "--channel", "vcan7"], tmp_path)
    assert "SocketCAN" in line or "vcan7" in line


def test_unusable_udp_channel(tmp_path):
    line = _hil(["--interface", "udp_multicast", "--channel", "not-an-address"], tmp_path)
    assert "multicast group address" in line


def test_dbc_that_does_not_parse(tmp_path):
    dbc = tmp_path / "broken.dbc"
    dbc.write_text("BO_ this is not a dbc\n")
    assert "does not parse" in _hil(["--dbc", str(dbc)], tmp_path)


def test_coefficient_file_that_does_not_parse(tmp_path):
    coef = tmp_path / "coef.json"
    coef.write_text("{not json")
    line = _hil(["--offline", "--coefficients", str(coef)], tmp_path)
    assert "coef.json" in line


def test_sched_fifo_not_permitted_is_a_note_not_an_error(monkeypatch):
    def refuse(*args):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(rt_setup.os, "sched_setscheduler", refuse)
    notes = rt_setup.prepare_realtime(cpu=None, lock_memory=False)
    rt_setup.release_realtime()
    assert any("SCHED_FIFO not permitted" in n for n in notes)


@pytest.mark.parametrize("runtime, period, note", [
    ("950000", "1000000", "stopped for 50 ms of every 1000 ms"),
    ("-1", "1000000", None),  # throttling off
    ("1000000", "1000000", None),
])
def test_the_kernels_rt_throttling_is_named_in_the_setup(tmp_path, monkeypatch, runtime,
                                                         period, note):
    (tmp_path / "sched_rt_runtime_us").write_text(runtime + "\n")
    (tmp_path / "sched_rt_period_us").write_text(period + "\n")
    monkeypatch.setattr(rt_setup, "RT_SYSCTL", str(tmp_path / "sched_rt_{}_us"))
    found = rt_setup.rt_throttle()
    assert found is None if note is None else note in found


@pytest.mark.parametrize("current, mode", [("99", []), ("-0.5", ["--offline"])])
def test_a_failsafe_current_the_damper_cannot_take_is_refused_before_any_work(
        tmp_path, current, mode):
    """The ECU process refuses a failsafe above i_max (3.5 A for the embedded damper) and
    CurrentCommand carries 0 .. 6.5535 A: the bench refuses it first, in one line, before the
    baseline and the folder (it reported an ECU that 'did not come up within 30 s')."""
    line = _hil(["--failsafe-current", current, "--duration", "0.5", *mode], tmp_path)
    assert f"--failsafe-current {float(current):g} A" in line and "3.5 A" in line, line
    assert not (tmp_path / "o").exists()
