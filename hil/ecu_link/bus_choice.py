"""Choosing and opening the CAN bus, with python-can's own options.

Precedence, as python-can's tools have it: ``--interface/--channel`` given on the command
line, then python-can's configuration file and environment (``CAN_INTERFACE``,
``CAN_CHANNEL``), then the bench's default: SocketCAN ``vcan0`` where the kernel has it, else
python-can's UDP multicast on this machine.
"""

from __future__ import annotations

import ipaddress
import os
import random
import socket
import subprocess
from dataclasses import dataclass
from pathlib import Path

import can

from can_protocol.errors import BusUnavailableError
from can_protocol.transport import open_bus as open_can_bus
from hil.errors import ConfigError

UDP_DEFAULT_GROUP = "239.74.163.2"  # python-can's default IPv4 group


@dataclass(frozen=True)
class BusChoice:
    """A python-can bus configuration and why it was chosen."""

    interface: str
    channel: str
    reason: str
    bitrate: int | None = None

    def args(self) -> list[str]:
        """The same choice as ``--interface/--channel`` options (for the ECU process)."""
        out = ["--interface", self.interface, "--channel", self.channel]
        if self.bitrate:
            out += ["--bitrate", str(self.bitrate)]
        return out


def vcan_exists(name: str = "vcan0") -> bool:
    """True when the network interface ``name`` exists (SocketCAN)."""
    return Path("/sys/class/net", name).exists()


def kernel_has_can() -> bool:
    """True when this kernel can open a CAN socket (SocketCAN support compiled in or loaded)."""
    try:
        s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    except (OSError, AttributeError):
        return False
    s.close()
    return True


def choose_bus(interface: str | None, channel: str | None, bitrate: int | None = None,
               private_group: bool = True) -> BusChoice:
    """Decide which bus to use; ``private_group`` picks a fresh UDP group for a spawned ECU."""
    if interface or channel:
        if not interface:
            raise ConfigError("--channel given without --interface; add e.g. "
                              "--interface socketcan")
        if interface not in can.VALID_INTERFACES:
            raise ConfigError(f"unknown CAN interface '{interface}'; choose one of "
                              f"{', '.join(sorted(can.VALID_INTERFACES))}")
        if interface == "socketcan":
            channel = channel or "vcan0"
            _check_socketcan(channel)
        if interface == "udp_multicast":
            channel = channel or _udp_group(private_group)
            _check_multicast_group(channel)
        if not channel:
            raise ConfigError(f"interface '{interface}' needs --channel")
        return BusChoice(interface, channel, "given on the command line", bitrate)
    try:
        config = can.util.load_config()
    except can.CanInterfaceNotImplementedError:
        config = {}  # python-can found no configured interface: use the bench's default
    if config.get("interface"):
        ch = str(config.get("channel") or "")
        return BusChoice(config["interface"], ch,
                         "from python-can's configuration (file or CAN_* environment)", bitrate)
    if vcan_exists("vcan0"):
        return BusChoice("socketcan", "vcan0", "SocketCAN vcan0 exists on this machine",
                         bitrate)
    why = ("this kernel has no CAN support" if not kernel_has_can()
           else "vcan0 does not exist (create it with `hil-run vcan-setup`, as root)")
    return BusChoice("udp_multicast", _udp_group(private_group),
                     f"python-can UDP multicast on this machine: {why}", bitrate)


def _udp_group(private: bool) -> str:
    """The default group, or a random one of 64,516 so that runs side by side stay apart."""
    if not private:
        return UDP_DEFAULT_GROUP
    return f"239.74.{random.randint(1, 254)}.{random.randint(1, 254)}"


def _check_multicast_group(channel: str) -> None:
    try:
        ok = ipaddress.ip_address(channel).is_multicast
    except ValueError:
        ok = False
    if not ok:
        raise ConfigError(f"udp_multicast channel '{channel}' is not a multicast group address; "
                          "give one like 239.74.163.2")


def _check_socketcan(channel: str) -> None:
    if not kernel_has_can():
        raise ConfigError("this kernel has no SocketCAN support (socket(AF_CAN) fails); use "
                          "--interface udp_multicast, or a Linux kernel with CAN and vcan")
    if not vcan_exists(channel):
        raise ConfigError(f"CAN interface '{channel}' does not exist; create it with "
                          f"`sudo hil-run vcan-setup --channel {channel}`")


def open_bus(choice: BusChoice, fd: bool = False) -> can.BusABC:
    """Open the chosen bus, for CAN FD frames with ``fd`` (BusUnavailableError, one line, when
    it will not open)."""
    kwargs: dict = {"interface": choice.interface, "channel": choice.channel}
    if choice.bitrate and choice.interface not in ("udp_multicast", "virtual"):
        kwargs["bitrate"] = choice.bitrate
    if fd:
        kwargs["fd"] = True
    return open_can_bus(**kwargs)


def _run_tool(cmd: list[str]) -> subprocess.CompletedProcess:
    """Run a system tool; ConfigError naming the package when it is not installed."""
    try:
        return subprocess.run(cmd, capture_output=True, text=True)
    except FileNotFoundError:
        package = {"modprobe": "kmod", "ip": "iproute2"}.get(cmd[0], cmd[0])
        raise ConfigError(f"`{cmd[0]}` is not installed; install {package} (apt-get install "
                          f"{package}) or create the interface by hand") from None


def setup_vcan(channel: str = "vcan0") -> str:
    """Create and bring up a virtual CAN interface (needs root); return what was done."""
    if vcan_exists(channel):
        return f"{channel} already exists"
    if os.geteuid() != 0:
        raise ConfigError(f"creating {channel} needs root; run `sudo hil-run vcan-setup`")
    try:  # vcan may be built in: without modprobe, ip alone may still do
        loaded = _run_tool(["modprobe", "vcan"]).stderr
    except ConfigError as exc:
        loaded = str(exc)
    made = _run_tool(["ip", "link", "add", "dev", channel, "type", "vcan"])
    if made.returncode != 0:
        detail = (made.stderr or loaded).strip().splitlines()
        why = detail[0] if detail else "ip failed"
        raise BusUnavailableError(f"cannot create {channel}: {why}; this kernel has no vcan "
                                  f"support ({loaded.strip() or 'use --interface udp_multicast'})")
    up = _run_tool(["ip", "link", "set", "up", channel])
    if up.returncode != 0:
        raise BusUnavailableError(f"cannot bring {channel} up: {up.stderr.strip()}")
    return f"created {channel}"
