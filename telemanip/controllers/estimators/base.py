"""The velocity-estimator interface: from quantised encoder angles to the state a law needs.

The realistic servo loop gives the controller angles only. An estimator turns the
stream of angles (and, for a model-based one, the torques the controller commanded)
into a :class:`~telemanip.model.signals.Measurement` of angles and velocities.

Ownership: the loop (``telemanip.loop.simulation.Simulation``) owns the estimator,
not the law. It feeds it every commanded torque after the supervisor's hooks (the
torque a model-based observer must know), and keeps it when the law is switched, so
the new law starts from a converged estimate. Each law names its default
(``Controller.default_estimator``); a run may pick another.
"""

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from telemanip.errors import ConfigurationError
from telemanip.model.robot import Robot
from telemanip.model.signals import Measurement


@dataclass(frozen=True)
class EstimatorParameter:
    """One scalar parameter of an estimator.

    Attributes:
        name: keyword in the constructor.
        default: default value.
        low: smallest accepted value.
        high: largest accepted value.
        unit: its unit.
        description: one line.
    """

    name: str
    default: float
    low: float
    high: float
    unit: str
    description: str

    def validate(self, value: "float | np.ndarray") -> "float | np.ndarray":
        """The value as a float, or as an (N,) array (one value per trial of a batch).

        Raises:
            ConfigurationError: not a number, or outside [low, high]; the bad value is named.
        """
        if isinstance(value, np.ndarray) and value.ndim == 1:
            return np.array([self.validate(v) for v in value])
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise ConfigurationError(f"estimator parameter {self.name} = {value!r} is not a number") from None
        if not (np.isfinite(number) and self.low <= number <= self.high):
            raise ConfigurationError(
                f"estimator parameter {self.name} = {number!r} {self.unit} is outside [{self.low:g}, {self.high:g}]"
            )
        return number


class VelocityEstimator(ABC):
    """Angles in, angles and velocities out, once per control period.

    Args:
        model: the controller's nominal model (used by model-based estimators).
        dt: control period [s].
        torque_delay: samples between a command and its action (the servo's d); model-based
            estimators use it to pair each interval with the torque that acted in it.
        **params: values for :attr:`params_spec`; omitted ones take their default. For a
            batch of N trials (angles of shape (6, N)) a parameter may be an (N,) array, one
            value per trial.
    """

    name: ClassVar[str] = ""
    params_spec: ClassVar[tuple[EstimatorParameter, ...]] = ()

    def __init__(self, model: Robot, dt: float, torque_delay: int = 0, **params: float) -> None:
        if not (np.isfinite(dt) and dt > 0.0):
            raise ConfigurationError(f"estimator period {dt!r} s must be positive")
        known = {p.name: p for p in self.params_spec}
        unknown = sorted(set(params) - set(known))
        if unknown:
            raise ConfigurationError(
                f"estimator {self.name} has no parameter {', '.join(map(repr, unknown))}; "
                f"its parameters are {', '.join(known) or 'none'}"
            )
        self.model = model
        self.dt = float(dt)
        self.torque_delay = int(torque_delay)
        self.params = {p.name: p.validate(params.get(p.name, p.default)) for p in self.params_spec}
        self.reset()

    def reset(self) -> None:  # noqa: B027 - optional hook
        """Forget the state: the next angles start the estimate at rest."""

    @abstractmethod
    def update(self, t: float, q_measured: np.ndarray) -> Measurement:
        """The estimate at time ``t`` [s] from this sample's encoder angles [rad], (6,) or (6, N)."""

    def commanded(self, tau: np.ndarray) -> None:  # noqa: B027 - only model-based estimators need it
        """The torque the controller sent this period [N m] (after saturation)."""

    @property
    def disturbance(self) -> np.ndarray | None:
        """Estimated acceleration the nominal model lacks [rad/s^2], or None if the estimator has no model."""
        return None

    @property
    def signals(self) -> dict[str, np.ndarray]:
        """Internal estimates for plots and laws, by name."""
        return {}
