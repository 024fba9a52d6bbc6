"""Rate control of the tip in the endoscope picture's axes, as joystick endoscope holders are steered.

A device at rest reads zero; deflecting it moves the tip at a speed proportional to the
deflection beyond a dead zone, up to :data:`MAX_SPEED` (the engine's own tip speed cap, 50 mm/s).
Axes are those of the picture (OpenCV's, as the scope's camera: x right, y down, z along the
view): *right* moves the tip (and so the picture's centre) right, *up* moves it up the picture,
*forward* inserts the scope. While the clutch button is held the tip holds whatever the device
reads; while the roll button is held the twist axis rolls the scope about its shaft.
"""

from dataclasses import dataclass

import numpy as np

#: Largest tip speed a master asks for [m/s] (the engine caps the tip at the same 50 mm/s).
MAX_SPEED = 0.05
#: Largest roll rate a master asks for [rad/s] (the engine's roll speed limit is 1 rad/s).
MAX_ROLL_RATE = 0.8
#: Deflection below which an axis reads zero (a sprung device rarely rests at exactly 0).
DEFAULT_DEAD_ZONE = 0.1


@dataclass(frozen=True)
class DeviceReading:
    """One reading of an input device, normalised.

    Attributes:
        right: deflection to the picture's right, in [-1, 1].
        up: deflection up the picture, in [-1, 1].
        forward: deflection into the patient (insert), in [-1, 1].
        twist: twist about the view axis, in [-1, 1] (rolls the scope while ``roll`` is held).
        clutch: the clutch button is held: the tip holds.
        roll: the roll button is held: ``twist`` rolls the scope.
    """

    right: float = 0.0
    up: float = 0.0
    forward: float = 0.0
    twist: float = 0.0
    clutch: bool = False
    roll: bool = False


def dead_zone(value: float, zone: float) -> float:
    """``value`` with the dead zone removed and the rest rescaled to reach 1 at full deflection."""
    value = max(-1.0, min(1.0, float(value)))
    if abs(value) <= zone:
        return 0.0
    return (abs(value) - zone) / (1.0 - zone) * (1.0 if value > 0 else -1.0)


class RateControl:
    """Device reading -> tip velocity (picture axes) and roll rate.

    Args:
        dead_zone: deflection that reads zero, in [0, 0.5).
        max_speed: tip speed at full deflection [m/s], at most :data:`MAX_SPEED`.
        max_roll_rate: roll rate at full twist [rad/s].
    """

    def __init__(
        self, dead_zone: float = DEFAULT_DEAD_ZONE, max_speed: float = MAX_SPEED, max_roll_rate: float = MAX_ROLL_RATE
    ) -> None:
        if not 0.0 <= dead_zone < 0.5:
            raise ValueError(f"dead zone {dead_zone!r} must lie in [0, 0.5)")
        if not 0.0 < max_speed <= MAX_SPEED:
            raise ValueError(f"max speed {max_speed!r} m/s must lie in (0, {MAX_SPEED}] m/s")
        self.dead_zone, self.max_speed, self.max_roll_rate = dead_zone, max_speed, max_roll_rate

    def command(self, reading: DeviceReading) -> tuple[np.ndarray, float]:
        """The tip velocity in the picture's axes [m/s] and the roll rate [rad/s] a reading asks for."""
        if reading.clutch:
            return np.zeros(3), 0.0
        zone = self.dead_zone
        twist = dead_zone(reading.twist, zone)
        if reading.roll:
            return np.zeros(3), self.max_roll_rate * twist
        # picture axes: x right, y down, z along the view (insert)
        deflection = np.array(
            [dead_zone(reading.right, zone), -dead_zone(reading.up, zone), dead_zone(reading.forward, zone)]
        )
        size = float(np.linalg.norm(deflection))
        if size > 1.0:
            deflection /= size  # a diagonal is no faster than a straight push
        return self.max_speed * deflection, 0.0
