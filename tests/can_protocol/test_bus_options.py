"""python-can's bus options, one copy: parsed by python-can's own ``add_bus_arguments``,
resolved with its configuration file and ``CAN_*`` environment, handed to a child process
as the same command line, refused where the interface's bus class cannot take them, and the
frames and bus load of CAN FD."""

from __future__ import annotations

import argparse
import json

import can
import pytest

from can_protocol import FrameCodec, loop_bus_load
from can_protocol.bus_options import (
    COMMAND_LINE,
    PYTHON_CAN_CONFIG,
    CanBusOptions,
    add_bus_options,
    check_interface,
    check_opened,
)
from can_protocol.busload import fd_frame_bits
from can_protocol.codec import FrameFormat
from can_protocol.errors import BusOptionError
from can_protocol.secoc import SecOc
from can_protocol.transport import open_bus

FD_TIMING = ["f_clock=80000000", "nom_brp=1", "nom_tseg1=119", "nom_tseg2=40", "nom_sjw=40",
             "data_brp=1", "data_tseg1=29", "data_tseg2=10", "data_sjw=10"]


def _parse(argv: list[str]) -> CanBusOptions:
    parser = argparse.ArgumentParser()
    add_bus_options(parser)
    return CanBusOptions.from_namespace(parser.parse_args(argv))


@pytest.fixture
def no_python_can_config(monkeypatch, tmp_path):
    """No python-can configuration file or CAN_* variable of the machine's."""
    monkeypatch.setenv("HOME", str(tmp_path))
    for name in ("CAN_INTERFACE", "CAN_CHANNEL", "CAN_BITRATE", "CAN_CONFIG"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setattr(can.util, "CONFIG_FILES", ["~/can.conf", "~/.canrc"])
    return tmp_path


def test_the_options_survive_the_command_line_of_a_child_process():
    given = _parse(["-i", "pcan", "-c", "PCAN_USBBUS1", "-b", "500000", "--fd",
                    "--data-bitrate", "2000000", "--timing", *FD_TIMING,
                    "--bus-kwargs", "state=ACTIVE", "device_id=3", "auto_reset=True"])
    again = _parse(given.argv())
    assert again == given
    assert isinstance(again.timing, can.BitTimingFd) and again.timing.data_bitrate == 2_000_000
    assert again.kwargs == {"state": "ACTIVE", "device_id": 3, "auto_reset": True}
    assert set(given.sources.values()) == {COMMAND_LINE}


def test_bitrate_switch_where_the_data_phase_is_faster():
    assert CanBusOptions(fd=True).bitrate_switch  # 2 Mbit/s assumed against 500 kbit/s
    assert not CanBusOptions(fd=True, bitrate=1_000_000, data_bitrate=1_000_000).bitrate_switch
    assert not CanBusOptions(data_bitrate=4_000_000).bitrate_switch  # classic: no switch
    fd_timing = _parse(["--fd", "--timing", *FD_TIMING[:-4], "data_brp=1", "data_tseg1=7",
                        "data_tseg2=2", "data_sjw=2"])  # 80 MHz / (1 + 7 + 2) = 8 Mbit/s
    assert (fd_timing.nominal_bitrate, fd_timing.data_phase_bitrate) == (500_000, 8_000_000)


def test_environment_and_config_file_are_resolved_and_the_command_line_wins(
        no_python_can_config, monkeypatch):
    (no_python_can_config / ".canrc").write_text(
        "[default]\ninterface = udp_multicast\nchannel = 239.74.9.9\nhop_limit = 2\n")
    monkeypatch.setenv("CAN_CHANNEL", "239.74.1.1")
    monkeypatch.setenv("CAN_CONFIG", json.dumps({"port": 43117}))
    got = _parse(["-b", "250000"]).resolved()
    assert (got.interface, got.channel, got.bitrate) == ("udp_multicast", "239.74.1.1", 250_000)
    assert got.kwargs == {"port": 43117, "hop_limit": 2}
    assert got.sources["bitrate"] == COMMAND_LINE
    assert got.sources["interface"] == got.sources["port"] == PYTHON_CAN_CONFIG
    mine = _parse(["-i", "udp_multicast", "-c", "239.74.2.2"]).resolved()
    assert mine.channel == "239.74.2.2" and mine.sources["channel"] == COMMAND_LINE


def test_no_configured_interface_stays_unset(no_python_can_config):
    assert _parse([]).resolved().interface is None


@pytest.mark.parametrize(("argv", "says"), [
    (["-i", "virtual", "-c", "x", "--fd"], "--fd: python-can's 'virtual' interface has no CAN FD"),
    (["-i", "udp_multicast", "-c", "239.1.1.1", "--timing", "f_clock=8000000", "brp=1",
      "tseg1=5", "tseg2=2", "sjw=1", "nof_samples=1"], "--timing: python-can's 'udp_multicast'"),
    (["-i", "udp_multicast", "-c", "239.1.1.1", "--bus-kwargs", "app_name=x"],
     "--bus-kwargs app_name: python-can's 'udp_multicast' interface takes no such parameter; "
     "it takes channel, fd, hop_limit, port, receive_own_messages"),
    (["-i", "socketcan", "-c", "vcan0", "--bus-kwargs", "port=1"], "--bus-kwargs port"),
    (["-i", "udp_multicast", "-c", "239.1.1.1", "--data-bitrate", "2000000"], "add --fd"),
    (["-i", "udp_multicast", "-c", "239.1.1.1", "--fd", "-b", "1000000", "--data-bitrate",
      "500000"], "below the nominal bit rate"),
    (["-i", "pcan", "--timing", *FD_TIMING], "CAN FD timing; add --fd"),
    (["-i", "nosuch"], "unknown CAN interface 'nosuch'"),
    (["-i", "pcan", "--fd", "--data-bitrate", "4000000", "--timing", *FD_TIMING],
     "--data-bitrate 4000000 is not the --timing's 2000000"),
])
def test_what_the_interface_cannot_take_is_refused_in_one_line(argv, says,
                                                               no_python_can_config):
    with pytest.raises(BusOptionError) as err:
        check_interface(_parse(argv).resolved())
    assert says in str(err.value) and "\n" not in str(err.value)


def test_what_the_interface_takes_passes(tmp_path):
    ok = _parse(["-i", "udp_multicast", "-c", "239.1.1.1", "--fd", "--bus-kwargs",
                 "port=43117", "hop_limit=1"])
    assert check_interface(ok) == []
    # a bus class that reads its **kwargs itself: handed over, python-can cannot check them
    assert check_interface(_parse(["-i", "pcan", "--bus-kwargs", "f_clock_mhz=80"])) == [
        "f_clock_mhz"]


def test_a_socketcan_interface_without_fd_mtu_is_refused_for_fd(tmp_path):
    (tmp_path / "vcan3").mkdir()
    (tmp_path / "vcan3" / "mtu").write_text("16\n")
    with pytest.raises(BusOptionError, match="MTU 16"):
        check_interface(_parse(["-i", "socketcan", "-c", "vcan3", "--fd"]), sysfs=tmp_path)
    (tmp_path / "vcan3" / "mtu").write_text("72\n")
    assert check_interface(_parse(["-i", "socketcan", "-c", "vcan3", "--fd"]),
                           sysfs=tmp_path) == []


def test_a_bus_that_came_up_classic_is_refused_for_fd():
    options = CanBusOptions(interface="udp_multicast", channel="239.74.3.3", fd=True)
    bus = open_bus(interface="udp_multicast", channel="239.74.3.3", fd=False)
    with pytest.raises(BusOptionError, match="classic CAN only"):
        check_opened(bus, options)
    fd_bus = open_bus(**options.can_kwargs())
    check_opened(fd_bus, options)
    fd_bus.shutdown()


STATUS = {"bench_state": 1, "untrusted_sender": 0, "sim_time": 0.0, "overruns": 0,
          "cmd_e2e_errors": 0}


def test_the_codec_sends_the_format_of_the_bus():
    fd = FrameCodec(frame_format=CanBusOptions(fd=True).frame_format())
    msg = fd.encode("BenchStatus", STATUS)
    assert msg.is_fd and msg.bitrate_switch and len(msg.data) == 8
    assert not FrameCodec().encode("BenchStatus", STATUS).is_fd
    no_brs = FrameCodec(frame_format=FrameFormat(fd=True, bitrate_switch=False))
    secured = SecOc(bytes(16)).secure(no_brs.encode("BenchStatus", STATUS))
    assert secured.is_fd and not secured.bitrate_switch  # SecOC keeps the bus's switch


def test_fd_bus_load_counts_the_data_phase_at_the_data_bit_rate():
    nominal, data = fd_frame_bits(8)
    assert (nominal, data) == (34, 113)  # ISO 11898-1:2015 FD frame, 8 bytes, 11-bit ID
    frames_per_s = 2 * 1000 + 2 * 10  # Sensors and CurrentCommand at 1 kHz, statuses 10 Hz
    brs = loop_bus_load(1000, fd=True, bitrate=500_000, data_bitrate=2_000_000)
    assert brs.bits_per_second == pytest.approx(frames_per_s * (34 + 113 / 4))
    assert brs.data_bitrate == 2_000_000
    flat = loop_bus_load(1000, fd=True, bitrate=500_000, bitrate_switch=False)
    assert flat.bits_per_second == pytest.approx(frames_per_s * (34 + 113))
    assert brs.load < loop_bus_load(1000).load < flat.load  # classic: 135 bits a frame
