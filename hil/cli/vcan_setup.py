"""``hil-run vcan-setup``: create and bring up a virtual CAN interface (needs root)."""

from __future__ import annotations

import argparse

from hil.ecu_link.bus_choice import setup_vcan

NAME = "vcan-setup"


def add_subparser(subparsers: argparse._SubParsersAction,
                  parent: argparse.ArgumentParser) -> None:
    """Register ``vcan-setup`` and its options."""
    p = subparsers.add_parser(NAME, parents=[parent],
                              description=__doc__.split("\n")[0])
    p.add_argument("--channel", default="vcan0", help="interface name (default vcan0)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    print(f"hil-run vcan-setup: {setup_vcan(args.channel)}")
    return 0
