"""The autocamera as its own program: the rule over the API (``telemanip camera auto``).

It asks for the camera's grant (``telemanip/control/camera``: the endoscope arm's motion alone, beside
the surgeon who holds control and moves the instruments), then, at :data:`RATE_HZ`, reads ``ECM``,
``PSM1`` and ``PSM2`` ``measured_cp`` and sends ``ECM`` ``servo_cp`` when the rule moves the camera.
The surgeon always wins: while they move the scope the engine refuses the camera's commands
(``surgeon_override``) and the rule starts afresh after; when they release control or choose
*manual*, the grant ends and so does this program, saying why.
"""

import time
from collections.abc import Callable

import numpy as np

from telemanip.autocamera.rule import AutoCamera, AutoCameraSettings
from telemanip.crtk.client import Arm, CrtkError
from telemanip.crtk.messages import rotation_of

#: Updates a second [Hz] (the engine's own autocamera runs at the master's 100 Hz too).
RATE_HZ = 100.0


def follow_instruments(
    ecm: Arm,
    settings: AutoCameraSettings | None = None,
    rate_hz: float = RATE_HZ,
    should_stop: Callable[[], bool] = lambda: False,
    say: Callable[[str], None] = print,
) -> str:
    """Run the rule over the API until ``should_stop()`` or the camera's grant ends; returns why it ended.

    Args:
        ecm: the endoscope arm, holding the camera's grant (:meth:`Arm.take_camera`) or control.
        settings: the rule's parameters.
        rate_hz: updates a second [Hz].
        should_stop: polled each update.
        say: where lines for a person go.
    """
    left_arm, right_arm = ecm.arm("PSM2"), ecm.arm("PSM1")
    rule = AutoCamera(settings)
    period = 1.0 / rate_hz
    next_time = time.monotonic()
    commands = 0
    while not should_stop():
        message = ecm.message("measured_cp")  # the pose and its stamp from one message
        if message is None:
            raise CrtkError(f"no measured_cp from ECM at {ecm.endpoint}")
        tip, orientation = np.array(message["position"]), message["orientation"]
        left, right = left_arm.measured_cp()[0], right_arm.measured_cp()[0]
        command = rule.update(float(message["stamp"]), tip, rotation_of(orientation), left, right)
        if command is not None:
            ecm.servo_cp(command.position, command.orientation)
            commands += 1
        for error in ecm.errors():
            if error.get("kind") == "surgeon_override":
                rule.reset()  # the surgeon moved the scope: start afresh from where they left it
            elif error.get("kind") == "not_holder":
                return (
                    "the engine ended the camera's grant: the surgeon released control or chose manual "
                    f"({commands} commands sent)"
                )
        next_time += period
        time.sleep(max(0.0, next_time - time.monotonic()))
    return f"stopped ({commands} commands sent)"


def run_camera(endpoint: str, token: str | None, should_stop: Callable[[], bool], say: Callable[[str], None]) -> int:
    """``telemanip camera auto``: take the camera's grant and follow the instruments; exit status."""
    try:
        with Arm("ECM", endpoint, token, client_name="autocamera") as ecm:
            ecm.take_camera()
            say(f"autocamera on {endpoint}: the scope follows PSM1 and PSM2 (Ctrl-C ends it)")
            say(follow_instruments(ecm, should_stop=should_stop, say=say))
    except CrtkError as error:
        say(f"telemanip camera: {error}")
        return 1
    return 0
