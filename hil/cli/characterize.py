"""``hil-run characterize OUT``: the MR damper on the rig FMU, the fit of the polynomial model
(eq. 4.1, both loops), the coefficient file and Figs. 7/8."""

from __future__ import annotations

import argparse
from pathlib import Path

from ecu.mr_model import DEFAULT_PATH
from hil.errors import ConfigError
from mr_rig.characterize import COEFFICIENTS_NAME, RigSettings, characterize

NAME = "characterize"


def add_subparser(subparsers: argparse._SubParsersAction,
                  parent: argparse.ArgumentParser) -> None:
    """Register ``characterize`` and its options (amplitude m, frequency Hz, dt s, currents A)."""
    d = RigSettings()
    p = subparsers.add_parser(NAME, parents=[parent],
                              description=__doc__.split("\n")[0])
    p.add_argument("out_dir", type=Path, help="folder for the plots and the samples")
    p.add_argument("--amplitude", type=float, default=d.amplitude,
                   help=f"piston amplitude [m] (default {d.amplitude})")
    p.add_argument("--freq", type=float, default=d.frequency,
                   help=f"piston frequency [Hz] (default {d.frequency})")
    p.add_argument("--cycles", type=int, default=d.cycles, help="recorded periods per current")
    p.add_argument("--settle-cycles", type=int, default=d.settle_cycles,
                   help="periods run before recording")
    p.add_argument("--dt", type=float, default=d.dt, help="communication step [s]")
    p.add_argument("--current-step", type=float, default=0.25, help="current step [A]")
    p.add_argument("--i-max", type=float, default=3.5, help="highest current [A]")
    p.add_argument("--fmi-version", type=int, choices=(2, 3), default=2)
    p.add_argument("--fmu", type=Path, help="another rig FMU (same variable names)")
    p.add_argument("--coefficients", type=Path, default=None,
                   help=f"where to write the coefficients (default OUT_DIR/{COEFFICIENTS_NAME}; "
                        f"the shipped {Path(DEFAULT_PATH).name} is never written)")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.set_defaults(func=run)


def settings_from_args(args: argparse.Namespace) -> RigSettings:
    """The rig settings the options give (currents 0, step, ..., i_max [A])."""
    if not args.current_step > 0 or not args.i_max > 0:
        raise ConfigError("--current-step and --i-max must be > 0")
    steps = int(round(args.i_max / args.current_step))
    if abs(steps * args.current_step - args.i_max) > 1e-9 * args.i_max:
        raise ConfigError(f"--i-max {args.i_max:g} A is not a multiple of --current-step "
                          f"{args.current_step:g} A (the currents are 0, step, ..., i-max)")
    currents = tuple(round(k * args.current_step, 9) for k in range(steps + 1))
    return RigSettings(amplitude=args.amplitude, frequency=args.freq,
                       settle_cycles=args.settle_cycles, cycles=args.cycles, dt=args.dt,
                       currents=currents, fmi_version=args.fmi_version)


def run(args: argparse.Namespace) -> int:
    """0 when the fit meets R^2 >= 0.97, else 1."""
    result = characterize(args.out_dir, settings_from_args(args), args.coefficients, args.fmu,
                          plots=not args.no_plots)
    if not result.meets_goal():
        print(f"hil-run characterize: fit below the goal (min R^2 {result.r2_min:.4f} < 0.97)")
        return 1
    return 0
