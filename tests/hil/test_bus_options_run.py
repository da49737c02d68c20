"""python-can's bus options reach every bus of a real-time run: the bench, the ECU process
it spawns and the bus monitor, on a real udp_multicast bus between real processes.

One run takes its bus from all three of python-can's sources at once: its config file
(``~/.canrc``: the interface), the environment (``CAN_CHANNEL``: the group) and the command
line (``--fd``, ``--bus-kwargs port=P``); a bus on another port would not carry the run.
"""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
from pathlib import Path

import can
import pytest

from can_protocol import loop_bus_load


def _hil(args: list[str], env: dict, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hil.cli", *args], capture_output=True,
                          text=True, env=env, cwd=cwd, timeout=300)


@pytest.fixture
def python_can_sources(tmp_path):
    """A HOME with python-can's config file, CAN_CHANNEL set; the group and a free port."""
    home = tmp_path / "home"
    home.mkdir()
    (home / ".canrc").write_text("[default]\ninterface = udp_multicast\nhop_limit = 1\n")
    group = f"239.74.{random.randint(1, 254)}.{random.randint(1, 254)}"
    port = random.randint(43200, 43999)
    env = {k: v for k, v in os.environ.items() if not k.startswith("CAN_")}
    env.update(HOME=str(home), CAN_CHANNEL=group, PYTHONUNBUFFERED="1",
               XDG_CACHE_HOME=os.environ.get("XDG_CACHE_HOME")
               or str(Path("~/.cache").expanduser()))
    return env, group, port


@pytest.mark.realtime
def test_fd_run_with_options_from_config_file_environment_and_command_line(
        tmp_path, python_can_sources):
    env, group, port = python_can_sources
    out = tmp_path / "run"
    res = _hil(["--road", "bump", "--duration", "1", "--fd", "--bus-kwargs", f"port={port}",
                "--compare", "none", "--no-plots", "--quiet", "--trace-format", "mf4",
                "--out", str(out)], env, tmp_path)
    assert res.returncode in (0, 3), res.stderr[-2000:]  # 3: degraded by a stall of the host
    s = json.loads((out / "summary.json").read_text())
    bus = s["can"]
    assert (bus["interface"], bus["channel"]) == ("udp_multicast", group)
    assert bus["bus_kwargs"] == {"port": port, "hop_limit": 1}
    assert bus["sources"]["interface"] == bus["sources"]["channel"] \
        == bus["sources"]["hop_limit"] == "python-can configuration (file or CAN_* environment)"
    assert bus["sources"]["port"] == bus["sources"]["fd"] == "command line"
    assert bus["fd"] and bus["bitrate_switch"] and bus["data_bitrate"] == 2_000_000
    expected = loop_bus_load(1000, fd=True, bitrate=500_000, data_bitrate=2_000_000)
    assert bus["bus_load_percent"] == round(100 * expected.load, 2)
    assert s["config"]["bus"]["fd"] and s["config"]["bus"]["bus_kwargs"] == {"port": port}

    frames = list(can.LogReader(out / "candump.log"))
    assert len(frames) == bus["frames_sent"] + bus["frames_received"]
    assert all(m.is_fd and m.bitrate_switch for m in frames)
    assert sum(not m.is_rx for m in frames) >= 1000 and sum(m.is_rx for m in frames) >= 1000
    text = (out / "candump.log").read_text()
    assert text.count("##1") == len(frames)  # candump's CAN FD lines, flags: bit rate switch
    assert bus["commands_used"] > 0.95 * 1000  # the ECU answered, on that port, in CAN FD
    with can.io.MF4Reader(out / "trace.mf4") as reader:
        mdf_frames = list(reader)
    assert len(mdf_frames) == len(frames) and all(m.is_fd and m.bitrate_switch
                                                  for m in mdf_frames)

    ecu = json.loads((out / "ecu_summary.json").read_text())
    assert ecu["bus"]["fd"] and ecu["bus"]["bus_kwargs"] == {"port": port, "hop_limit": 1}
    assert ecu["bus"]["channel"] == group
    monitor = json.loads((out / "bus_monitor.json").read_text())
    assert monitor["bus"]["bus_kwargs"]["port"] == port
    assert monitor["frames"] == monitor["fd_frames"] >= len(frames) - 10


@pytest.mark.realtime
def test_ecu_run_takes_its_bus_from_the_environment(tmp_path, python_can_sources):
    env, group, port = python_can_sources
    env = dict(env, CAN_INTERFACE="udp_multicast", CAN_CONFIG=json.dumps({"port": port}))
    (Path(env["HOME"]) / ".canrc").unlink()
    proc = subprocess.Popen([sys.executable, "-m", "ecu.cli", "--fd", "--summary",
                             str(tmp_path / "ecu.json")], stdout=subprocess.PIPE, text=True,
                            env=env, cwd=tmp_path)
    try:
        lines = [proc.stdout.readline() for _ in range(2)]
    finally:
        proc.terminate()
        proc.wait(20)
    assert f"ready on udp_multicast {group} (CAN FD)" in lines[1]
    bus = json.loads((tmp_path / "ecu.json").read_text())["bus"]
    assert bus["bus_kwargs"] == {"port": port}
    assert bus["sources"]["interface"] == bus["sources"]["port"] \
        == "python-can configuration (file or CAN_* environment)"


@pytest.mark.parametrize(("args", "says"), [
    (["--interface", "udp_multicast", "--timing", "f_clock=8000000", "brp=1", "tseg1=5",
      "tseg2=2", "sjw=1", "nof_samples=1"], "--timing: python-can's 'udp_multicast' interface "
                                             "takes no bit timing"),
    (["--interface", "udp_multicast", "--bus-kwargs", "app_name=x"],
     "--bus-kwargs app_name: python-can's 'udp_multicast' interface takes no such parameter"),
    (["--interface", "virtual", "--channel", "x", "--fd"], "has no CAN FD"),
    (["--data-bitrate", "4000000"], "--data-bitrate is the CAN FD data phase; add --fd"),
    (["--offline", "--fd", "--bus-kwargs", "port=43117"],
     "--fd, --bus-kwargs port: python-can's bus options; each applies only to a real-time "
     "run"),
])
def test_options_the_interface_cannot_take_are_refused_before_any_work(args, says, tmp_path,
                                                                       python_can_sources):
    env, _, _ = python_can_sources
    out = tmp_path / "refused"
    res = _hil(["--road", "bump", "--duration", "1", *args, "--out", str(out)], env, tmp_path)
    assert res.returncode == 2
    line = res.stderr.strip()
    assert says in line and "\n" not in line and "Traceback" not in line
    assert not out.exists()  # refused before the baseline and the folder


def test_replay_in_process_refuses_bus_options(tmp_path, python_can_sources):
    env, _, _ = python_can_sources
    res = _hil(["replay", str(tmp_path), "--interface", "udp_multicast"], env, tmp_path)
    assert res.returncode == 2
    assert "the bus options apply to --ecu external" in res.stderr
    assert "\n" not in res.stderr.strip()


def test_the_intruder_refuses_what_its_interface_cannot_take(tmp_path, python_can_sources):
    env, group, _ = python_can_sources
    res = subprocess.run([sys.executable, str(Path(__file__).parents[2] / "tools" /
                                              "can_intruder.py"), "--interface",
                          "udp_multicast", "--channel", group, "--bus-kwargs", "bitrate_x=1",
                          "--log", str(tmp_path / "log.jsonl")], capture_output=True,
                         text=True, env=env, timeout=60)
    assert res.returncode == 2
    assert res.stderr.strip() == ("can_intruder: error: --bus-kwargs bitrate_x: python-can's "
                                  "'udp_multicast' interface takes no such parameter; it takes "
                                  "channel, fd, hop_limit, port, receive_own_messages")


@pytest.mark.parametrize(("args", "says"), [
    (["--timing", "f_clock=8000000", "brp=1", "tseg1=5", "tseg2=2", "sjw=1", "nof_samples=1"],
     "--timing: python-can's 'udp_multicast' interface takes no bit timing"),
    (["--data-bitrate", "2000000"], "--data-bitrate is the CAN FD data phase; add --fd"),
    (["--bitrate", "1000000", "--fd", "--data-bitrate", "500000"],
     "--data-bitrate 500000 is below the nominal bit rate 1000000"),
    (["--bus-kwargs", "app_name=x"], "--bus-kwargs app_name: python-can's 'udp_multicast'"),
])
def test_ecu_run_refuses_what_its_interface_cannot_take(args, says, tmp_path,
                                                        python_can_sources):
    env, group, _ = python_can_sources
    res = subprocess.run([sys.executable, "-m", "ecu.cli", "--interface", "udp_multicast",
                          "--channel", group, *args], capture_output=True, text=True, env=env,
                         cwd=tmp_path, timeout=60)
    assert res.returncode == 2
    assert res.stderr.strip().startswith("ecu-run: error: ") and says in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
