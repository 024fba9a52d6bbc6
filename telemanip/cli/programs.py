"""``telemanip master`` and ``telemanip camera``: programs on the engine's API (device rate control, autocamera)."""

import argparse
import sys

from telemanip.cli.arguments import UsageError, choice, finite_float
from telemanip.crtk.keys import DEFAULT_ENDPOINT


def add_parser(commands) -> None:
    """Add ``telemanip master`` and ``telemanip camera`` to the subcommands."""
    master = commands.add_parser("master", help="drive the arm from an input device, through the API")
    master.add_argument("device", help="spacemouse | gamepad")
    master.add_argument("--endpoint", default=DEFAULT_ENDPOINT, help=f"the engine's API (default {DEFAULT_ENDPOINT})")
    master.add_argument("--token", default=None, help="the token `telemanip serve` printed (beyond loopback)")
    master.add_argument(
        "--rate", type=finite_float, default=100.0, help="device reads and setpoints a second [Hz] (default 100)"
    )
    master.add_argument(
        "--dead-zone", type=finite_float, default=0.1, help="deflection that reads zero, 0-0.5 (default 0.1)"
    )
    master.set_defaults(handler=master_command)
    camera = commands.add_parser("camera", help="run the autocamera as its own program, through the API")
    camera.add_argument("mode", help="auto: the scope follows the instruments (PSM1, PSM2)")
    camera.add_argument("--endpoint", default=DEFAULT_ENDPOINT, help=f"the engine's API (default {DEFAULT_ENDPOINT})")
    camera.add_argument("--token", default=None, help="the token `telemanip serve` printed (beyond loopback)")
    camera.set_defaults(handler=camera_command)


#: ``telemanip master`` devices: name -> (module, opener).
MASTER_DEVICES = {
    "spacemouse": ("telemanip.masters.spacemouse", "open_spacemouse"),
    "gamepad": ("telemanip.masters.gamepad", "open_gamepad"),
}


def master_command(args: argparse.Namespace) -> int:
    """``telemanip master DEVICE``: rate control of the tip from a SpaceMouse or a gamepad, over the API."""
    import importlib

    from telemanip.crtk import Arm, CrtkError
    from telemanip.masters import MasterLoop, RateControl
    from telemanip.masters.spacemouse import DeviceMissingError

    name = choice(args.device, MASTER_DEVICES, "device")
    if not 1.0 <= args.rate <= 1000.0:
        raise UsageError(f"--rate {args.rate:g} Hz must lie in [1, 1000] Hz")
    try:
        control = RateControl(dead_zone=args.dead_zone)
    except ValueError as error:
        raise UsageError(str(error)) from None
    module, opener = MASTER_DEVICES[name]
    try:
        read = getattr(importlib.import_module(module), opener)()
    except DeviceMissingError as error:
        print(f"telemanip: error: no {name}: {error}", file=sys.stderr)
        return 2
    try:
        with Arm(endpoint=args.endpoint, token=args.token, client_name=f"{name} master") as arm:
            sent = MasterLoop(arm, read, control, args.rate).run(say=print)
    except CrtkError as error:
        print(f"telemanip: error: {error}", file=sys.stderr)
        return 2
    print(f"telemanip: sent {sent} setpoints; control released")
    return 0


def camera_command(args: argparse.Namespace) -> int:
    """``telemanip camera auto``: the autocamera as its own process, holding the camera's grant."""
    import signal

    from telemanip.autocamera.api_client import run_camera

    choice(args.mode, ("auto",), "camera mode")
    interrupted: list[int] = []  # a handler must not take a lock: it appends, the loop polls
    previous = signal.signal(signal.SIGINT, lambda number, frame: interrupted.append(number))
    try:
        return run_camera(args.endpoint, args.token, should_stop=lambda: bool(interrupted), say=print)
    finally:
        signal.signal(signal.SIGINT, previous)
