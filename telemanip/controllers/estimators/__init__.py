"""Velocity estimators by name: what the realistic servo loop's controller uses instead of a tachometer."""

from telemanip.controllers.estimators.backward_difference import BackwardDifference
from telemanip.controllers.estimators.base import EstimatorParameter, VelocityEstimator
from telemanip.controllers.estimators.levant import LevantDifferentiator
from telemanip.controllers.estimators.model_observer import ModelObserver, observer_gain
from telemanip.errors import ConfigurationError
from telemanip.model.robot import Robot

#: Registered estimators in the order the CLI lists them.
ESTIMATORS: dict[str, type[VelocityEstimator]] = {
    cls.name: cls for cls in (BackwardDifference, ModelObserver, LevantDifferentiator)
}


def make_estimator(name: str, model: Robot, dt: float, torque_delay: int = 0, **params: float) -> VelocityEstimator:
    """Build a registered estimator on the controller's nominal model.

    Raises:
        ConfigurationError: unknown name or a bad parameter.
    """
    try:
        cls = ESTIMATORS[name]
    except KeyError:
        raise ConfigurationError(f"unknown velocity estimator {name!r}; known: {', '.join(ESTIMATORS)}") from None
    return cls(model, dt, torque_delay, **params)


__all__ = [
    "ESTIMATORS",
    "BackwardDifference",
    "EstimatorParameter",
    "LevantDifferentiator",
    "ModelObserver",
    "VelocityEstimator",
    "make_estimator",
    "observer_gain",
]
