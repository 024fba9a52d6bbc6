"""A master on the API: read a device, integrate its rate command, stream ``servo_cp``.

The target starts where the arm is (``setpoint_cp``) when control is taken and moves by the
reading's velocity, turned from the picture's axes into the trocar frame by the scope's own
orientation (for the 0 deg scope the camera is the tip frame). If the engine holds the tip back
(a limit, the fixture), the target does not run away from it: it stays within
:data:`MAX_LEAD_M` of the setpoint.
"""

import math
import time
from collections.abc import Callable

import numpy as np

from telemanip.crtk.client import Arm
from telemanip.crtk.messages import rotation_of
from telemanip.masters.rate_control import DeviceReading, RateControl

#: Largest distance the integrated target may run ahead of the engine's setpoint [m].
MAX_LEAD_M = 0.005


def _about_z(quaternion, angle: float) -> list[float]:
    """``quaternion`` (x, y, z, w) turned by ``angle`` [rad] about its own z axis."""
    x, y, z, w = quaternion
    c, s = math.cos(angle / 2.0), math.sin(angle / 2.0)
    # q * (0, 0, s, c)
    return [x * c + y * s, y * c - x * s, z * c + w * s, w * c - z * s]


class MasterLoop:
    """Stream a device's rate commands to an arm.

    Args:
        arm: a connected client (it takes control in :meth:`start`).
        read: returns the device's current reading.
        control: the rate mapping.
        rate_hz: how often the device is read and a setpoint sent [Hz].
    """

    def __init__(
        self, arm: Arm, read: Callable[[], DeviceReading], control: RateControl | None = None, rate_hz: float = 100.0
    ) -> None:
        self.arm, self.read, self.control, self.dt = arm, read, control or RateControl(), 1.0 / rate_hz
        self.target: np.ndarray | None = None
        self.orientation: list[float] | None = None

    def start(self) -> None:
        """Take control and anchor the target where the arm is."""
        self.arm.take_control()
        self.target, orientation = self.arm.setpoint_cp()
        self.orientation = [float(c) for c in orientation]

    def step(self) -> None:
        """Read the device once and send one setpoint."""
        velocity, roll_rate = self.control.command(self.read())
        setpoint, _ = self.arm.setpoint_cp()
        # the picture's axes in the trocar frame: the scope's tip frame (0 deg optics)
        self.target = self.target + rotation_of(self.orientation) @ velocity * self.dt
        lead = self.target - setpoint
        distance = float(np.linalg.norm(lead))
        if distance > MAX_LEAD_M:
            self.target = setpoint + lead * (MAX_LEAD_M / distance)  # held back: do not wind up
        if roll_rate:
            self.orientation = _about_z(self.orientation, roll_rate * self.dt)
        self.arm.servo_cp(self.target, self.orientation)

    def run(self, seconds: float | None = None, say: Callable[[str], None] | None = None) -> int:
        """Step at the loop's rate for ``seconds`` [s] (until Ctrl-C if None); returns the setpoints sent."""
        self.start()
        if say is not None:
            say(f"telemanip: the master drives {self.arm.name} at {1 / self.dt:.0f} Hz (Ctrl-C stops)")
        sent, began = 0, time.monotonic()
        next_step = began
        try:
            while seconds is None or time.monotonic() - began < seconds:
                self.step()
                sent += 1
                next_step += self.dt
                time.sleep(max(0.0, next_step - time.monotonic()))
        except KeyboardInterrupt:
            pass
        finally:
            self.arm.hold()
            self.arm.release_control()
        return sent
