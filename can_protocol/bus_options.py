"""python-can's bus options, one copy for every process that opens the run's bus.

The options are python-can's own (:func:`can.cli.add_bus_arguments`: ``-i/--interface``,
``-c/--channel``, ``-b/--bitrate``, ``--fd``, ``--data-bitrate``, ``--timing``,
``--bus-kwargs``), read into one :class:`CanBusOptions`. :meth:`CanBusOptions.resolved` adds what
python-can's configuration file and ``CAN_*`` environment give (``can.util.load_config``:
what the command line gives wins), so that the bench resolves the bus once and hands the same
options, as the same command-line options (:meth:`CanBusOptions.argv`), to every process it
starts: the ECU, the bus monitor, an intruder.

:func:`check_interface` refuses, in one line, what the interface cannot take, where python-can
can tell: its bus class's ``__init__`` names its parameters, and when it does not read its
``**kwargs`` itself (they go to ``BusABC``, which ignores them) those are all it takes; so
``--fd`` on a class without ``fd``, ``--timing`` on one without ``timing`` and a
``--bus-kwargs`` key it does not name are refused there. Classes that read their ``**kwargs``
(PCAN, Kvaser, Vector, ...) are handed every option and the run records that python-can could
not check them. Once the bus is open, :func:`check_opened` refuses a bus that came up without
CAN FD although FD was asked for (python-can's ``BusABC.protocol``).

Frames: with ``--fd`` every frame both sides send is a CAN FD frame
(:class:`can_protocol.codec.FrameFormat`), with bit rate switch when the data phase is
faster than the arbitration phase (:attr:`CanBusOptions.bitrate_switch`); the data phase is
``--data-bitrate``, else the one of an FD ``--timing``, else :data:`FD_DATA_BITRATE` [bit/s].
"""

from __future__ import annotations

import argparse
import inspect
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import can
from can.cli import add_bus_arguments
from can.interface import _get_class_for_interface

from can_protocol.busload import DEFAULT_BITRATE, FD_DATA_BITRATE
from can_protocol.codec import FrameFormat
from can_protocol.errors import BusOptionError
from can_protocol.transport import open_bus

__all__ = [
    "BUS_OPTION_KEYS",
    "DEFAULT_BITRATE",
    "FD_DATA_BITRATE",
    "CanBusOptions",
    "add_bus_options",
    "check_interface",
    "check_opened",
    "node_options",
    "open_checked",
    "timing_from_dict",
]

CANFD_MTU = 72  # bytes, <linux/can.h>: a SocketCAN interface that carries CAN FD frames
#: python-can's options that are not ``--bus-kwargs`` (the namespace's attribute names)
BUS_OPTION_KEYS = ("interface", "channel", "bitrate", "fd", "data_bitrate", "timing")
#: the keys python-can's configuration reads a bit timing from (``can.util._dict2timing``)
TIMING_KEYS = frozenset({"f_clock", "brp", "tseg1", "tseg2", "sjw", "nof_samples", "nom_brp",
                         "nom_tseg1", "nom_tseg2", "nom_sjw", "data_brp", "data_tseg1",
                         "data_tseg2", "data_sjw"})
COMMAND_LINE = "command line"
PYTHON_CAN_CONFIG = "python-can configuration (file or CAN_* environment)"


#: What each of python-can's bus options does here (its own help is generic).
_HELP = {
    "bitrate": "nominal (arbitration) bit rate [bit/s]: the bus-load check's, and the "
               "interface's where its bus class takes one (default 500000 for the check)",
    "fd": "CAN FD: every frame both nodes send is a CAN FD frame, with bit rate switch when "
          "the data phase is faster; refused where the interface has no CAN FD",
    "data_bitrate": "CAN FD data-phase bit rate [bit/s] (needs --fd or --secoc; default "
                    "2000000 for the bus-load check)",
    "timing": "python-can's bit timing, e.g. f_clock=8000000 brp=1 tseg1=5 tseg2=2 sjw=1 "
              "nof_samples=1, or nom_*/data_* ones with --fd; refused where the interface "
              "takes none",
    "bus_kwargs": "keyword arguments of the interface's bus class, e.g. port=43117 "
                  "hop_limit=1 for udp_multicast, app_name=... for vector; refused where the "
                  "bus class names no such parameter (and ignores the rest); recorded",
}


def add_bus_options(parser: argparse.ArgumentParser, group_title: str | None = None) -> None:
    """python-can's bus options on ``parser`` (``can.cli.add_bus_arguments``); the interface
    is checked by :meth:`CanBusOptions.resolved` (one line naming the valid ones) rather than
    by argparse's choices."""
    add_bus_arguments(parser, group_title=group_title)
    for action in parser._actions:
        if action.dest == "interface":
            action.choices = None
            action.metavar = "INTERFACE"
            action.help = (f"python-can interface: {', '.join(sorted(can.VALID_INTERFACES))} "
                           "(left out: python-can's config file or CAN_INTERFACE)")
        elif action.dest in _HELP:
            action.help = _HELP[action.dest]


def timing_from_dict(values: Mapping[str, int] | None) -> can.BitTiming | can.BitTimingFd | None:
    """python-can's bit timing of its parameters (CAN FD when they are nom_*/data_*)."""
    if not values:
        return None
    kind = can.BitTimingFd if "nom_brp" in values else can.BitTiming
    try:
        return kind(**{k: int(v) for k, v in values.items()}, strict=False)
    except (TypeError, ValueError) as exc:
        raise BusOptionError(f"--timing: {exc}") from None


def _timing_dict(timing: can.BitTiming | can.BitTimingFd | None) -> dict[str, int] | None:
    return None if timing is None else {k: int(v) for k, v in dict(timing).items()}


@dataclass(frozen=True)
class CanBusOptions:
    """One bus's python-can options (bit rates in bit/s); ``kwargs`` are the bus class's own
    keyword arguments (``--bus-kwargs``, or other keys of python-can's configuration)."""

    interface: str | None = None
    channel: str | None = None
    bitrate: int | None = None
    fd: bool = False
    data_bitrate: int | None = None
    timing: can.BitTiming | can.BitTimingFd | None = None
    kwargs: Mapping[str, Any] = field(default_factory=dict)
    #: where each option came from (COMMAND_LINE, PYTHON_CAN_CONFIG, or the bench's default)
    sources: Mapping[str, str] = field(default_factory=dict, compare=False)

    @classmethod
    def of(cls, *, kwargs: Mapping[str, Any] | None = None, **given: Any) -> CanBusOptions:
        """The options given (None or False: not given), their source the command line."""
        set_ = {k: v for k, v in given.items() if v is not None and v is not False}
        kwargs = dict(kwargs or {})
        return cls(**set_, kwargs=kwargs, sources=dict.fromkeys([*set_, *kwargs], COMMAND_LINE))

    @classmethod
    def from_namespace(cls, ns: argparse.Namespace) -> CanBusOptions:
        """The options :func:`add_bus_options` parsed (those not given stay unset)."""
        return cls.of(kwargs=getattr(ns, "bus_kwargs", None),
                      **{k: getattr(ns, k, None) for k in BUS_OPTION_KEYS})

    def given(self) -> dict[str, Any]:
        """The options that are set, as python-can's keyword arguments."""
        out: dict[str, Any] = {k: getattr(self, k) for k in BUS_OPTION_KEYS
                               if getattr(self, k) not in (None, False)}
        return {**self.kwargs, **out}

    def resolved(self) -> CanBusOptions:
        """These options with what python-can's configuration file and ``CAN_*`` environment
        add (``can.util.load_config``; the options set here win). The interface stays None
        when no source names one. BusOptionError (one line) for a configuration python-can
        refuses."""
        given = self.given()
        valid = ", ".join(sorted(can.VALID_INTERFACES))
        if self.interface and self.interface not in can.VALID_INTERFACES:
            raise BusOptionError(f"unknown CAN interface '{self.interface}'; choose one of "
                                 f"{valid}")
        try:
            config = dict(can.util.load_config(config=dict(given)))
        except can.CanInterfaceNotImplementedError as exc:
            if '"None"' in str(exc):
                return self  # no source names an interface
            raise BusOptionError(f"python-can's configuration: {exc}; choose one of "
                                 f"{valid}") from None
        except (ValueError, TypeError) as exc:
            raise BusOptionError(f"python-can's bus configuration: {exc}") from None
        values = {k: config.pop(k, None) for k in BUS_OPTION_KEYS}
        values["fd"] = bool(values["fd"])
        sources = dict(self.sources)
        for key in [*values, *config]:
            if key not in given and (values.get(key) or key in config):
                sources[key] = PYTHON_CAN_CONFIG
        return CanBusOptions(**values, kwargs=config, sources=sources)

    def with_defaults(self, interface: str, channel: str, why: str) -> CanBusOptions:
        """These options on ``interface``/``channel`` chosen by the bench (``why``)."""
        sources = {**self.sources, "interface": why, "channel": why}
        return replace(self, interface=interface, channel=channel, sources=sources)

    @property
    def nominal_bitrate(self) -> int:
        """The arbitration phase [bit/s]: ``--bitrate``, else the timing's, else 500 kbit/s."""
        if self.bitrate:
            return int(self.bitrate)
        rate = getattr(self.timing, "nom_bitrate", None) or getattr(self.timing, "bitrate", None)
        return int(rate) if rate else DEFAULT_BITRATE

    @property
    def data_phase_bitrate(self) -> int:
        """The CAN FD data phase [bit/s]: ``--data-bitrate``, else an FD timing's, else
        :data:`FD_DATA_BITRATE`."""
        if self.data_bitrate:
            return int(self.data_bitrate)
        return int(getattr(self.timing, "data_bitrate", None) or FD_DATA_BITRATE)

    @property
    def bitrate_switch(self) -> bool:
        """CAN FD frames switch to the data bit rate when it is above the nominal one."""
        return self.fd and self.data_phase_bitrate > self.nominal_bitrate

    def frame_format(self) -> FrameFormat:
        """The format of the frames sent on this bus."""
        return FrameFormat(self.fd, self.bitrate_switch)

    def can_kwargs(self) -> dict[str, Any]:
        """What ``can.Bus`` is given: every option set, the bus kwargs included."""
        return self.given()

    def argv(self) -> list[str]:
        """The same options as python-can's command-line options (for a child process)."""
        out: list[str] = []
        for flag, key in (("--interface", "interface"), ("--channel", "channel"),
                          ("--bitrate", "bitrate"), ("--data-bitrate", "data_bitrate")):
            if getattr(self, key) is not None:
                out += [flag, str(getattr(self, key))]
        out += ["--fd"] if self.fd else []
        timing = _timing_dict(self.timing)
        if timing:
            out += ["--timing", *(f"{k}={v}" for k, v in timing.items())]
        kwargs = {k: v for k, v in self.kwargs.items() if v is not None}
        if kwargs:
            out += ["--bus-kwargs", *(f"{k}={v}" for k, v in kwargs.items())]
        return out

    def to_json(self) -> dict[str, Any]:
        """The options as summary.json records them."""
        return {"interface": self.interface, "channel": self.channel,
                "bitrate": self.nominal_bitrate, "bitrate_given": self.bitrate is not None,
                "fd": self.fd, "data_bitrate": self.data_phase_bitrate if self.fd else None,
                "bitrate_switch": self.bitrate_switch, "timing": _timing_dict(self.timing),
                "bus_kwargs": {k: v if isinstance(v, (int, float, bool)) else str(v)
                               for k, v in self.kwargs.items()},
                "sources": dict(self.sources)}


def _named_parameters(cls: type) -> tuple[set[str], bool]:
    """The parameters ``cls.__init__`` names, and whether it reads its ``**kwargs`` itself
    (beyond handing them to ``super().__init__``, i.e. to ``BusABC``, which ignores them)."""
    sig = inspect.signature(cls.__init__)
    named = {n for n, p in sig.parameters.items()
             if n != "self" and p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL)}
    var = [n for n, p in sig.parameters.items() if p.kind is p.VAR_KEYWORD]
    if not var:
        return named, False
    try:
        source = inspect.getsource(cls.__init__)
    except (OSError, TypeError):
        return named, True  # cannot tell
    body = re.sub(r"def __init__\((.|\n)*?\)\s*(->[^:]*)?:", "", source, count=1)
    body = re.sub(r"super\(\)\.__init__\([^()]*\)", "", body)
    body = re.sub(rf"\b{var[0]}\.update\(", "", body)  # adds for BusABC, reads nothing
    body = re.sub(r'"""(.|\n)*?"""', "", body)
    return named, re.search(rf"\b{var[0]}\b", body) is not None


def _bus_class(interface: str) -> type:
    try:
        return _get_class_for_interface(interface)
    except Exception as exc:  # python-can raises assorted errors for a missing library
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise BusOptionError(f"python-can's '{interface}' interface cannot be loaded: "
                             f"{first}") from None


def check_interface(options: CanBusOptions, sysfs: Path = Path("/sys/class/net")) -> list[str]:
    """Refuse (BusOptionError, one line) what ``options.interface`` cannot take, where
    python-can can tell (see the module's docstring); the bus kwargs it could not check."""
    iface = options.interface or ""
    if options.data_bitrate is not None and not options.fd:
        raise BusOptionError("--data-bitrate is the CAN FD data phase; add --fd")
    if options.bitrate is not None and not options.bitrate > 0:
        raise BusOptionError(f"--bitrate must be > 0 bit/s (got {options.bitrate})")
    if options.fd and options.data_phase_bitrate < options.nominal_bitrate:
        raise BusOptionError(f"--data-bitrate {options.data_phase_bitrate} is below the "
                             f"nominal bit rate {options.nominal_bitrate}; CAN FD's data "
                             "phase is at least as fast")
    _check_timing_rates(options)
    if isinstance(options.timing, can.BitTimingFd) and not options.fd:
        raise BusOptionError("--timing with nom_*/data_* parameters is a CAN FD timing; add "
                             "--fd")
    if isinstance(options.timing, can.BitTiming) and options.fd:
        raise BusOptionError("--fd needs a CAN FD --timing (f_clock, nom_brp, nom_tseg1, "
                             "nom_tseg2, nom_sjw, data_brp, data_tseg1, data_tseg2, data_sjw)")
    named, reads_kwargs = _named_parameters(_bus_class(iface))
    if reads_kwargs:
        return sorted(options.kwargs)
    what = f"python-can's '{iface}' interface"
    if options.fd and "fd" not in named:
        raise BusOptionError(f"--fd: {what} has no CAN FD (its bus takes no 'fd')")
    if options.timing is not None and "timing" not in named:
        raise BusOptionError(f"--timing: {what} takes no bit timing (it takes "
                             f"{', '.join(sorted(named))})")
    unknown = sorted(set(options.kwargs) - named - TIMING_KEYS)
    if unknown:
        raise BusOptionError(f"--bus-kwargs {', '.join(unknown)}: {what} takes no such "
                             f"parameter; it takes {', '.join(sorted(named))}")
    if iface == "socketcan" and options.fd and options.channel:
        _check_fd_mtu(sysfs / str(options.channel) / "mtu", str(options.channel))
    return []


def _check_timing_rates(options: CanBusOptions) -> None:
    """A bit rate given beside a --timing must be the timing's."""
    timing = options.timing
    if timing is None:
        return
    nominal = getattr(timing, "nom_bitrate", None) or getattr(timing, "bitrate", None)
    for flag, given, own in (("--bitrate", options.bitrate, nominal),
                             ("--data-bitrate", options.data_bitrate,
                              getattr(timing, "data_bitrate", None))):
        if given is not None and own is not None and int(given) != int(own):
            raise BusOptionError(f"{flag} {given} is not the --timing's {own} bit/s; give "
                                 "one of them")


def _check_fd_mtu(path: Path, channel: str) -> None:
    try:
        mtu = int(path.read_text())
    except (OSError, ValueError):
        return  # no such interface here: opening it says so
    if mtu < CANFD_MTU:
        raise BusOptionError(f"--fd: SocketCAN {channel} carries classic frames only (MTU "
                             f"{mtu}); `ip link set {channel} mtu {CANFD_MTU}` makes it CAN FD")


def node_options(options: CanBusOptions, needs_fd: bool = False) -> CanBusOptions:
    """A node's bus (an ECU, an intruder) from the options it was given: resolved with
    python-can's configuration, CAN FD with ``needs_fd``, an interface required, checked
    against it (BusOptionError, one line)."""
    options = options.resolved()
    if needs_fd:
        options = replace(options, fd=True)
    if options.interface is None:
        raise BusOptionError("no CAN interface: give --interface (and --channel), or set "
                             "python-can's config file or CAN_INTERFACE")
    check_interface(options)
    return options


def open_checked(options: CanBusOptions, receive_ids: Iterable[int] | None = None
                 ) -> can.BusABC:
    """The bus of ``options`` opened with every one of them (:func:`open_bus`, with its
    kernel filter for ``receive_ids``), refused when it came up without the CAN FD asked for
    (:func:`check_opened`)."""
    bus = open_bus(receive_ids, **options.can_kwargs())
    check_opened(bus, options)
    return bus


def check_opened(bus: can.BusABC, options: CanBusOptions) -> None:
    """Refuse a bus that python-can opened without CAN FD although ``options`` ask for it
    (the bus is shut down first)."""
    if options.fd and getattr(bus, "protocol", None) is can.CanProtocol.CAN_20:
        bus.shutdown()
        raise BusOptionError(f"--fd: the {options.interface} bus '{options.channel}' came up "
                             "classic CAN only (python-can's protocol CAN_20)")
