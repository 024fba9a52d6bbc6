"""The controller interface and the computed-torque structure every model-based law shares.

A controller sees only what a real one sees: the measured joints, the reference and
its own *nominal* robot model. It never sees the plant's true parameters.
"""

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pinocchio as pin

from telemanip.controllers.estimators.base import VelocityEstimator
from telemanip.controllers.tuning import OBSERVER_BANDWIDTH
from telemanip.errors import ConfigurationError
from telemanip.model.robot import Robot
from telemanip.model.signals import JointReference, Measurement


@dataclass(frozen=True)
class Gain:
    """Declaration of one tunable gain (the app builds its sliders from these).

    Attributes:
        name: keyword of the gain in the controller's constructor.
        default: default value, one number or six per-joint numbers.
        low: smallest accepted value.
        high: largest accepted value.
        unit: unit of the gain, e.g. ``"1/s^2"``.
        description: one line saying what it does.
    """

    name: str
    default: float | tuple[float, ...]
    low: float
    high: float
    unit: str
    description: str

    def validate(self, value: float | np.ndarray) -> np.ndarray:
        """The gain as a (6,) array, or a ConfigurationError naming the bad value."""
        array = np.asarray(value, float)
        if array.ndim == 0:
            array = np.full(6, float(array))
        if array.shape != (6,):
            raise ConfigurationError(f"gain {self.name} must be one or six numbers, got {value!r}")
        bad = ~np.isfinite(array) | (array < self.low) | (array > self.high)
        if np.any(bad):
            j = int(np.argmax(bad))
            raise ConfigurationError(
                f"gain {self.name} = {float(array[j])!r} {self.unit} at joint {j + 1} "
                f"is outside [{self.low:g}, {self.high:g}]"
            )
        return array


class Controller(ABC):
    """A joint-torque control law.

    Args:
        model: the controller's nominal robot model.
        dt: control period [s] (laws with internal dynamics integrate over it).
        **gains: values for the gains in :attr:`gains_spec`; omitted ones take their default.
    """

    name: ClassVar[str] = ""
    gains_spec: ClassVar[tuple[Gain, ...]] = ()
    #: The velocity estimator this law runs on in the realistic servo loop, and its parameters.
    default_estimator: ClassVar[str] = "observer"
    default_estimator_params: ClassVar[dict[str, float]] = {"bandwidth": OBSERVER_BANDWIDTH}
    #: The loop's velocity estimator (set by the loop; None in the ideal loop): a law may read its state.
    estimator: "VelocityEstimator | None" = None

    def __init__(self, model: Robot, dt: float = 1e-3, **gains: float | np.ndarray) -> None:
        if not (np.isfinite(dt) and dt > 0.0):
            raise ConfigurationError(f"control period {dt!r} s must be positive")
        self.model = model
        self.dt = float(dt)
        self._pin_model = model.model
        self._pin_data = model.model.createData()  # our own workspace, not shared with the plant
        known = {gain.name: gain for gain in self.gains_spec}
        unknown = sorted(set(gains) - set(known))
        if unknown:
            raise ConfigurationError(
                f"{self.name} has no gain {', '.join(map(repr, unknown))}; its gains are {', '.join(known)}"
            )
        self.gains: dict[str, np.ndarray] = {}
        for gain in self.gains_spec:
            self.gains[gain.name] = gain.validate(gains.get(gain.name, gain.default))
        self.reset()

    def set_gain(self, name: str, value: float | np.ndarray) -> None:
        """Change one gain while running (validated like the constructor's)."""
        for gain in self.gains_spec:
            if gain.name == name:
                self.gains[name] = gain.validate(value)
                return
        raise ConfigurationError(f"{self.name} has no gain {name!r}")

    def reset(self) -> None:  # noqa: B027 - optional hook, stateless laws keep it empty
        """Forget internal state (adaptive parameters, filters). Stateless laws do nothing."""

    @abstractmethod
    def __call__(self, measurement: Measurement, reference: JointReference) -> np.ndarray:
        """Joint torque command [N m] for the measured state and the reference."""

    @property
    def signals(self) -> dict[str, np.ndarray]:
        """Internal signals for plots (e.g. sliding surface ``s``), by name."""
        return {}

    @property
    def compensation(self) -> np.ndarray | None:
        """The part of the last command that stands for what the nominal model lacks [N m], or None.

        A law that learns the unmodelled torque (friction, mismatch) names it here; the loop
        takes it out of the torque it feeds a model-based observer, whose model then holds
        what the law has learned instead of leaving it all to the observer's lumped state.
        """
        return None


class ComputedTorqueController(Controller):
    """Base of the computed-torque laws: tau = M_hat(q) qdd_r + N_hat(q, qd) + feedback.

    The model part is evaluated with one ``pin.rnea(q, qd, qdd_r)``, which is
    ``M_hat qdd_r + N_hat`` without assembling M (DESIGN.md section 7).
    """

    def computed_torque(self, q: np.ndarray, qd: np.ndarray, qdd_r: np.ndarray) -> np.ndarray:
        """Nominal inverse dynamics M_hat(q) qdd_r + N_hat(q, qd) [N m], armature included, no friction."""
        return pin.rnea(self._pin_model, self._pin_data, q, qd, qdd_r)
