"""What the user may change about the simulated robot: its draw, disturbance, friction, sensors and servo loop."""

from dataclasses import dataclass

import numpy as np

from telemanip.errors import ConfigurationError
from telemanip.sim.disturbance import DEFAULT_AMPLITUDE, KINDS, parse_amplitude
from telemanip.sim.servo import ServoConfig


@dataclass(frozen=True)
class PlantSettings:
    """What the user may change about the simulated robot.

    Attributes:
        uncertainty: relative spread of the true masses and inertias.
        seed: seed of that draw, of the sensor noise and of the disturbance.
        disturbance: ``none``, ``sine``, ``step`` or ``noise``.
        disturbance_amplitude: per-joint amplitude [N m].
        friction: friction in the plant (never in the controller's model).
        sensor_noise: encoder quantisation and sensor noise.
        servo: servo loop between law and plant, ``realistic`` or ``ideal`` (``telemanip.sim.servo``).
    """

    uncertainty: float = 0.2
    seed: int = 0
    disturbance: str = "none"
    disturbance_amplitude: tuple[float, ...] = DEFAULT_AMPLITUDE
    friction: bool = True
    sensor_noise: bool = False
    servo: str = "realistic"

    def describe(self) -> str:
        """One line: ``uncertainty 0.2, seed 0, disturbance none (5,5,2,0.5,0.5,0.2 N m), friction on, ...``."""
        amplitude = ",".join(f"{a:g}" for a in self.disturbance_amplitude)
        return (
            f"uncertainty {self.uncertainty:g}, seed {self.seed}, disturbance {self.disturbance} ({amplitude} N m), "
            f"friction {'on' if self.friction else 'off'}, sensor noise {'on' if self.sensor_noise else 'off'}, "
            f"servo {self.servo}"
        )

    def validate(self) -> None:
        """Raise ConfigurationError naming the bad value."""
        if not isinstance(self.uncertainty, int | float) or isinstance(self.uncertainty, bool):
            raise ConfigurationError(f"uncertainty {self.uncertainty!r} must be a number")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise ConfigurationError(f"seed {self.seed!r} must be a non-negative integer")
        for name in ("friction", "sensor_noise"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigurationError(f"{name} {getattr(self, name)!r} must be true or false")
        ServoConfig(self.servo)
        if not (np.isfinite(self.uncertainty) and 0.0 <= self.uncertainty < 1.0):
            raise ConfigurationError(f"uncertainty {self.uncertainty!r} must lie in [0, 1)")
        if not isinstance(self.disturbance, str) or self.disturbance not in KINDS:
            raise ConfigurationError(f"unknown disturbance {self.disturbance!r}; known: {', '.join(KINDS)}")
        parse_amplitude(self.disturbance_amplitude)
