"""Control laws, by name. ``CONTROLLERS`` is what the CLI and the app offer.

Every law runs one trial or a batch of trials (:class:`Controller`, :func:`batch_controller`).
"""

from collections.abc import Sequence

from telemanip.controllers.afsmc_ctc import AdaptiveFuzzySlidingComputedTorque
from telemanip.controllers.base import ComputedTorqueController, Controller, Gain
from telemanip.controllers.fuzzy_smc_ctc import FuzzySlidingComputedTorque
from telemanip.controllers.pd_ctc import PDComputedTorque
from telemanip.controllers.pd_gravity import PDGravity
from telemanip.controllers.slotine_li import SlotineLiAdaptive
from telemanip.controllers.smc_ctc import SlidingModeComputedTorque
from telemanip.errors import ConfigurationError
from telemanip.model.batch_dynamics import BatchDynamics
from telemanip.model.robot import Robot

#: Registered laws in the order the CLI and the app list them.
CONTROLLERS: dict[str, type[Controller]] = {
    cls.name: cls
    for cls in (
        PDComputedTorque,
        SlidingModeComputedTorque,
        FuzzySlidingComputedTorque,
        AdaptiveFuzzySlidingComputedTorque,
        PDGravity,
        SlotineLiAdaptive,
    )
}


def make_controller(name: str, model: Robot, dt: float = 1e-3, **gains: float) -> Controller:
    """Build a registered controller on a nominal model.

    Args:
        name: registered law name.
        model: the nominal model the law uses.
        dt: control period [s].
        **gains: gain values by name; omitted ones take their defaults.

    Raises:
        ConfigurationError: unknown name or bad gains.
    """
    try:
        cls = CONTROLLERS[name]
    except KeyError:
        raise ConfigurationError(f"unknown controller {name!r}; known: {', '.join(CONTROLLERS)}") from None
    return cls(model, dt=dt, **gains)


def batch_controller(controllers: Sequence[Controller], dynamics: BatchDynamics | None = None) -> Controller:
    """One controller running N single-trial controllers of one law, one trial each (:meth:`Controller.batch`).

    Args:
        controllers: the single controllers, all of one law.
        dynamics: the batch's nominal dynamics; built from the first controller's model if None.

    Raises:
        ConfigurationError: no controllers, mixed laws or control periods.
    """
    controllers = list(controllers)
    if not controllers:
        raise ConfigurationError("a batched law needs at least one controller")
    return type(controllers[0]).batch(controllers, dynamics)


__all__ = [
    "CONTROLLERS",
    "AdaptiveFuzzySlidingComputedTorque",
    "ComputedTorqueController",
    "Controller",
    "FuzzySlidingComputedTorque",
    "Gain",
    "PDComputedTorque",
    "PDGravity",
    "SlidingModeComputedTorque",
    "SlotineLiAdaptive",
    "batch_controller",
    "make_controller",
]
