"""The master-side tremor filter and tip speed limit.

A critically damped second-order low-pass on the commanded tip position,

    p'' = w^2 (p_master - p) - 2 w p',     w = 2 pi f_c,

with |p'| clipped to the tip speed limit. Its gain at frequency f is
1 / (1 + (f / f_c)^2): at the default 2 Hz cutoff physiological tremor (8-12 Hz)
is attenuated 17-37 times (-25 to -31 dB) while a deliberate 0.5 Hz motion keeps
94 % of its amplitude. The filter's state also gives the smooth tip velocity and
acceleration the joint reference needs. With the tremor filter off, the cutoff is
raised to :data:`UNFILTERED_CUTOFF_HZ`, fast enough to feel direct but still smooth
over a 1 ms control step.
"""

from typing import NamedTuple

import numpy as np

from telemanip.errors import ConfigurationError

#: Cutoff used when the tremor filter is off [Hz].
UNFILTERED_CUTOFF_HZ = 25.0


class TipSample(NamedTuple):
    """The filtered tip command at one control step (trocar frame).

    Attributes:
        position: [m].
        velocity: [m/s].
        acceleration: [m/s^2].
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


def filter_gain(frequency_hz: float, cutoff_hz: float) -> float:
    """Amplitude gain of the critically damped second-order low-pass at ``frequency_hz``."""
    return 1.0 / (1.0 + (frequency_hz / cutoff_hz) ** 2)


class TipFilter:
    """Second-order tremor filter with a speed limit, stepped once per control period.

    Args:
        position: initial tip position [m].
        cutoff_hz: cutoff frequency [Hz].
        max_speed: tip speed limit [m/s].
    """

    def __init__(self, position: np.ndarray, cutoff_hz: float = 2.0, max_speed: float = 0.05) -> None:
        self.set_cutoff(cutoff_hz)
        self.set_max_speed(max_speed)
        #: acceleration limit [m/s^2], or None (the tremor filter's low cutoff keeps a hand's moves gentle)
        self.max_acceleration: float | None = None
        self.reset(position)

    def set_cutoff(self, cutoff_hz: float) -> None:
        """Change the cutoff frequency [Hz]."""
        if not (np.isfinite(cutoff_hz) and 0.05 <= cutoff_hz <= 200.0):
            raise ConfigurationError(f"tremor filter cutoff {cutoff_hz!r} Hz must lie in [0.05, 200]")
        self.cutoff_hz = float(cutoff_hz)
        self._omega = 2.0 * np.pi * self.cutoff_hz

    def set_max_speed(self, max_speed: float) -> None:
        """Change the tip speed limit [m/s]."""
        if not (np.isfinite(max_speed) and max_speed > 0.0):
            raise ConfigurationError(f"tip speed limit {max_speed!r} m/s must be positive")
        self.max_speed = float(max_speed)

    def reset(self, position: np.ndarray) -> None:
        """Rest at ``position`` [m]."""
        self.position = np.array(position, float)
        self.velocity = np.zeros(3)
        self.acceleration = np.zeros(3)

    def step(self, target: np.ndarray, dt: float) -> TipSample:
        """Advance one control period towards ``target`` [m] and return the new sample.

        Semi-implicit Euler on the filter's state; the speed clip keeps the sample's
        acceleration consistent with the velocity actually used.
        """
        w = self._omega
        acceleration = w * w * (target - self.position) - 2.0 * w * self.velocity
        limit = self.max_acceleration
        if limit is not None:
            size = float(np.sqrt(acceleration @ acceleration))
            if size > limit:
                acceleration *= limit / size
        velocity = self.velocity + dt * acceleration
        speed = float(np.sqrt(velocity @ velocity))
        if speed > self.max_speed:
            velocity *= self.max_speed / speed
            acceleration = (velocity - self.velocity) / dt
        self.position = self.position + dt * velocity
        self.velocity, self.acceleration = velocity, acceleration
        return TipSample(self.position.copy(), velocity.copy(), acceleration.copy())
