"""Choosing and opening the CAN bus, with python-can's own options.

Precedence, as python-can's tools have it, option by option: python-can's options given on
the command line (:class:`can_protocol.bus_options.CanBusOptions`), then python-can's
configuration file and environment (``CAN_INTERFACE``, ``CAN_CHANNEL``, ``CAN_BITRATE``,
``CAN_CONFIG``), then the bench's default bus: SocketCAN ``vcan0`` where the kernel has it,
else python-can's UDP multicast on this machine. The bus chosen is resolved once and every
process of the run is handed the same options (:meth:`BusChoice.args`).
"""

from __future__ import annotations

import ipaddress
import os
import random
import re
import socket
import subprocess
from dataclasses import dataclass, replace
from pathlib import Path

import can

from can_protocol.bus_options import COMMAND_LINE, CanBusOptions, check_interface, open_checked
from can_protocol.errors import BusUnavailableError
from hil.errors import ConfigError

UDP_DEFAULT_GROUP = "239.74.163.2"  # python-can's default IPv4 group
#: A name Linux takes for a network interface (IFNAMSIZ 16 with the NUL; no '/', ':', space)
ARPHRD_CAN = 280  # the kernel's link type of a CAN (and vcan) interface, if_arp.h
_VALID_IFNAME = re.compile(r"[^/:\s]{1,15}")


@dataclass(frozen=True)
class BusChoice:
    """A python-can bus configuration (resolved: command line, python-can's configuration,
    the bench's default) and why it was chosen."""

    options: CanBusOptions
    reason: str
    #: bus kwargs handed over that python-can could not check (its bus class reads **kwargs)
    unchecked: tuple[str, ...] = ()

    @property
    def interface(self) -> str:
        return str(self.options.interface)

    @property
    def channel(self) -> str:
        return str(self.options.channel or "")

    def args(self) -> list[str]:
        """The same bus as python-can's command-line options (the ECU, the bus monitor)."""
        return self.options.argv()

    def to_json(self) -> dict:
        """What summary.json records of the bus (see :meth:`CanBusOptions.to_json`)."""
        return {**self.options.to_json(), "reason": self.reason,
                "unchecked_bus_kwargs": list(self.unchecked)}


def vcan_exists(name: str = "vcan0") -> bool:
    """True when the network interface ``name`` exists (SocketCAN)."""
    return Path("/sys/class/net", name).exists()


def _net_type(name: str) -> int | None:
    """The ARPHRD type of the network interface ``name`` (280 for CAN), None if unreadable."""
    try:
        return int(Path("/sys/class/net", name, "type").read_text())
    except (OSError, ValueError):
        return None


def kernel_has_can() -> bool:
    """True when this kernel can open a CAN socket (SocketCAN support compiled in or loaded)."""
    try:
        s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    except (OSError, AttributeError):
        return False
    s.close()
    return True


def choose_bus(options: CanBusOptions, private_group: bool = True,
               needs_fd: bool = False) -> BusChoice:
    """Decide which bus to use and check that its interface takes the options (ConfigError or
    BusOptionError, one line); ``private_group`` picks a fresh UDP group for a spawned ECU,
    ``needs_fd`` (SecOC frames, a replay of CAN FD frames) makes the bus CAN FD."""
    if options.interface and options.interface not in can.VALID_INTERFACES:
        raise ConfigError(f"unknown CAN interface '{options.interface}'; choose one of "
                          f"{', '.join(sorted(can.VALID_INTERFACES))}")
    resolved = options.resolved()
    if needs_fd:
        resolved = replace(resolved, fd=True)
    if resolved.interface is None:
        if options.channel:
            raise ConfigError("--channel given without --interface; add e.g. "
                              "--interface socketcan")
        resolved, reason = _default_bus(resolved, private_group)
    else:
        reason = ("given on the command line" if resolved.sources.get("interface") == COMMAND_LINE
                  else "from python-can's configuration (file or CAN_* environment)")
        resolved = _checked_channel(resolved, private_group)
    return BusChoice(resolved, reason, tuple(check_interface(resolved)))


def _default_bus(options: CanBusOptions, private_group: bool) -> tuple[CanBusOptions, str]:
    """The bench's default: SocketCAN vcan0 where it exists, else UDP multicast."""
    if vcan_exists("vcan0"):
        why = "SocketCAN vcan0 exists on this machine"
        return options.with_defaults("socketcan", "vcan0", why), why
    why = ("this kernel has no CAN support" if not kernel_has_can()
           else "vcan0 does not exist (create it with `hil-run vcan-setup`, as root)")
    reason = f"python-can UDP multicast on this machine: {why}"
    return options.with_defaults("udp_multicast", _udp_group(private_group), reason), reason


def _checked_channel(options: CanBusOptions, private_group: bool) -> CanBusOptions:
    """The channel of a named interface, its default filled in and checked."""
    channel = options.channel
    if options.interface == "socketcan":
        channel = channel or "vcan0"
        _check_socketcan(str(channel))
    if options.interface == "udp_multicast":
        channel = channel or _udp_group(private_group)
        _check_multicast_group(str(channel))
    if not channel:
        raise ConfigError(f"interface '{options.interface}' needs --channel")
    if channel == options.channel:
        return options
    return replace(options, channel=channel,
                   sources={**options.sources, "channel": "the bench's default"})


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


def open_bus(choice: BusChoice) -> can.BusABC:
    """Open the chosen bus with every one of its options (BusUnavailableError, one line,
    when it will not open or comes up without the CAN FD it was asked for)."""
    return open_checked(choice.options)


def _run_tool(cmd: list[str]) -> subprocess.CompletedProcess:
    """Run a system tool; ConfigError naming the package when it is not installed."""
    try:
        return subprocess.run(cmd, capture_output=True, text=True)
    except FileNotFoundError:
        package = {"modprobe": "kmod", "ip": "iproute2"}.get(cmd[0], cmd[0])
        raise ConfigError(f"`{cmd[0]}` is not installed; install {package} (apt-get install "
                          f"{package}) or create the interface by hand") from None


def setup_vcan(channel: str = "vcan0") -> str:
    """Create and bring up a virtual CAN interface (needs root); return what was done. A name
    Linux refuses (empty, longer than 15 characters, with '/', ':' or white space) is refused
    first, root or not."""
    if not _VALID_IFNAME.fullmatch(channel):
        raise ConfigError(f"--channel '{channel}' is not a Linux interface name (1 to 15 "
                          "characters, no '/', ':' or white space)")
    if vcan_exists(channel):
        if _net_type(channel) != ARPHRD_CAN:
            raise ConfigError(f"{channel} exists and is not a CAN interface; give --channel "
                              "a free name (or a vcan's)")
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
