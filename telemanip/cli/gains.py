"""``telemanip gains``: every law's gains with their units, ranges and defaults."""

import argparse

from telemanip.cli.arguments import choice
from telemanip.controllers import CONTROLLERS


def add_parser(commands) -> None:
    """Add ``telemanip gains`` to the subcommands."""
    gains = commands.add_parser("gains", help="list each law's gains with units, ranges and defaults")
    gains.add_argument("--controller", default=None, help="only this law")
    gains.set_defaults(handler=gains_command)


def gains_command(args: argparse.Namespace) -> int:
    """``telemanip gains``: the declared gains of every law."""
    names = [args.controller] if args.controller else list(CONTROLLERS)
    for name in names:
        choice(name, CONTROLLERS, "controller")
        print(f"{name}: {CONTROLLERS[name].__doc__.strip().splitlines()[0]}")
        for gain in CONTROLLERS[name].gains_spec:
            default = gain.default if isinstance(gain.default, float) else ",".join(f"{v:g}" for v in gain.default)
            bounds = f"[{gain.unit}] in {gain.interval()}"  # (0, 500]: a feedback gain refuses 0
            print(f"  {gain.name:18} {bounds}, default {default}: {gain.description}")
    return 0
