"""External disturbance torques on the joints: none, sine, step or band-limited noise."""

import math
from dataclasses import dataclass, field

import numpy as np

from telemanip.errors import ConfigurationError

KINDS = ("none", "sine", "step", "noise")

#: The paper-style default amplitude per joint [N m].
DEFAULT_AMPLITUDE = (5.0, 5.0, 2.0, 0.5, 0.5, 0.2)


def parse_amplitude(text: str | float | tuple | list | np.ndarray) -> np.ndarray:
    """Six amplitudes [N m] from one number, six comma-separated numbers, or a sequence.

    Raises:
        ConfigurationError: not one or six finite numbers >= 0.
    """
    if isinstance(text, str):
        try:
            values = [float(part) for part in text.split(",")]
        except ValueError:
            message = f"disturbance amplitude {text!r} is not one or six comma-separated numbers"
            raise ConfigurationError(message) from None
    else:
        values = list(np.atleast_1d(np.asarray(text, float)))
    if len(values) == 1:
        values = values * 6
    amplitude = np.array(values, float)
    if amplitude.shape != (6,) or not np.all(np.isfinite(amplitude)) or np.any(amplitude < 0.0):
        raise ConfigurationError(f"disturbance amplitude {text!r} must be one or six finite numbers >= 0 [N m]")
    return amplitude


@dataclass(frozen=True, eq=False)
class Disturbance:
    """A disturbance torque, evaluated once per control period and held over it.

    Attributes:
        kind: ``"none"``, ``"sine"`` (A sin(2 pi f t + phase)), ``"step"`` (A from ``step_time`` on)
            or ``"noise"`` (Gaussian, first-order low-pass of bandwidth ``frequency``,
            standard deviation A).
        amplitude: per-joint amplitude A [N m].
        frequency: sine frequency, or noise bandwidth [Hz].
        step_time: time the step starts [s].
        seed: seed of the noise.
        phase: phase of the sine [rad] (0: the paper's sine, zero at t = 0).
    """

    kind: str = "none"
    amplitude: np.ndarray = field(default_factory=lambda: np.array(DEFAULT_AMPLITUDE))
    frequency: float = 1.0
    step_time: float = 1.0
    seed: int = 0
    phase: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ConfigurationError(f"disturbance {self.kind!r} is not one of {', '.join(KINDS)}")
        object.__setattr__(self, "amplitude", parse_amplitude(self.amplitude))
        if not (np.isfinite(self.frequency) and self.frequency > 0.0):
            raise ConfigurationError(f"disturbance frequency {self.frequency!r} Hz must be positive")
        if not np.isfinite(self.phase):
            raise ConfigurationError(f"disturbance phase {self.phase!r} rad must be finite")
        self.reset()

    def reset(self) -> None:
        """Restart the noise sequence from its seed."""
        rng = np.random.default_rng(self.seed)
        object.__setattr__(self, "_rng", rng)
        object.__setattr__(self, "_state", rng.normal(size=6))

    def torque(self, t: float, dt: float) -> np.ndarray:
        """Disturbance torque over the control period starting at ``t`` [N m].

        Args:
            t: time [s].
            dt: control period [s] (the noise filter's step).
        """
        if self.kind == "none":
            return np.zeros(6)
        if self.kind == "sine":
            return self.amplitude * math.sin(2.0 * math.pi * self.frequency * t + self.phase)
        if self.kind == "step":
            return self.amplitude if t >= self.step_time else np.zeros(6)
        # Unit-variance AR(1): x' = a x + sqrt(1 - a^2) w keeps the variance at 1.
        a = np.exp(-2.0 * np.pi * self.frequency * dt)
        state = a * self._state + np.sqrt(1.0 - a * a) * self._rng.normal(size=6)
        object.__setattr__(self, "_state", state)
        return self.amplitude * state

    def describe(self) -> dict:
        """The parameters, for run records."""
        return {
            "kind": self.kind,
            "amplitude_Nm": self.amplitude.tolist(),
            "frequency_Hz": self.frequency,
            "step_time_s": self.step_time,
            "phase_rad": self.phase,
            "seed": self.seed,
        }
