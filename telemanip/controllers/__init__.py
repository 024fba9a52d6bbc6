"""Control laws, by name. ``CONTROLLERS`` is what the CLI and the app offer."""

from telemanip.controllers.base import ComputedTorqueController, Controller, Gain
from telemanip.controllers.pd_ctc import PDComputedTorque
from telemanip.errors import ConfigurationError
from telemanip.robot import Robot

CONTROLLERS: dict[str, type[Controller]] = {cls.name: cls for cls in (PDComputedTorque,)}


def make_controller(name: str, model: Robot, **gains: float) -> Controller:
    """Build a registered controller on a nominal model.

    Raises:
        ConfigurationError: unknown name or bad gains.
    """
    try:
        cls = CONTROLLERS[name]
    except KeyError:
        raise ConfigurationError(f"unknown controller {name!r}; known: {', '.join(CONTROLLERS)}") from None
    return cls(model, **gains)


__all__ = ["CONTROLLERS", "ComputedTorqueController", "Controller", "Gain", "PDComputedTorque", "make_controller"]
