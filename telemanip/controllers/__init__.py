"""Control laws, by name. ``CONTROLLERS`` is what the CLI and the app offer.

Every law runs one trial or a batch of trials (:class:`Controller`, :func:`batch_controller`).

A law of your own is one :class:`Controller` subclass (``examples/add_a_law.py``). Register
it with :func:`register_controller` for this process; for every process telemanip starts
(the app's engine, a sweep's workers) name it where they look when they import this
package: ``TELEMANIP_LAWS="module:Class,..."`` in the environment, or an entry point of
group ``telemanip.laws`` in your package's metadata.
"""

import importlib
import os
from collections.abc import Sequence
from importlib import metadata

from telemanip.controllers.afsmc_ctc import AdaptiveFuzzySlidingComputedTorque
from telemanip.controllers.base import ComputedTorqueController, Controller, Gain
from telemanip.controllers.fuzzy_smc_ctc import FuzzySlidingComputedTorque
from telemanip.controllers.pd_ctc import PDComputedTorque
from telemanip.controllers.pd_gravity import PDGravity
from telemanip.controllers.slotine_li import SlotineLiAdaptive
from telemanip.controllers.smc_ctc import SlidingModeComputedTorque
from telemanip.errors import ConfigurationError
from telemanip.model.dynamics import Dynamics
from telemanip.model.robot import Robot


class LawRegistry(dict):
    """The registered laws by name, in the order the CLI and the app list them.

    The laws named by entry points (group ``telemanip.laws``) and by ``$TELEMANIP_LAWS`` are
    registered at the registry's first use, not when this package is imported: a law's
    module usually imports more of telemanip, which may be half-imported at that moment.
    """

    _plugins_loaded = False

    def _load_plugins(self) -> None:
        if not self._plugins_loaded:
            self._plugins_loaded = True
            _register_plugins()

    def __getitem__(self, name: str) -> type[Controller]:
        self._load_plugins()
        return super().__getitem__(name)

    def __contains__(self, name: object) -> bool:
        self._load_plugins()
        return super().__contains__(name)

    def __iter__(self):
        self._load_plugins()
        return super().__iter__()

    def __len__(self) -> int:
        self._load_plugins()
        return super().__len__()

    def get(self, name: str, default=None):
        self._load_plugins()
        return super().get(name, default)

    def keys(self):
        self._load_plugins()
        return super().keys()

    def values(self):
        self._load_plugins()
        return super().values()

    def items(self):
        self._load_plugins()
        return super().items()


#: Registered laws in the order the CLI and the app list them.
CONTROLLERS: LawRegistry = LawRegistry(
    (cls.name, cls)
    for cls in (
        PDComputedTorque,
        SlidingModeComputedTorque,
        FuzzySlidingComputedTorque,
        AdaptiveFuzzySlidingComputedTorque,
        PDGravity,
        SlotineLiAdaptive,
    )
)

#: The law every command, the app and a run configuration start with unless told otherwise: the
#: paper's adaptive fuzzy sliding computed torque.
DEFAULT_CONTROLLER = AdaptiveFuzzySlidingComputedTorque.name

#: The environment variable naming laws to register in every process, ``module:Class`` comma-separated.
LAWS_VARIABLE = "TELEMANIP_LAWS"


def register_controller(cls: type[Controller]) -> type[Controller]:
    """Offer a law under its ``name`` to the CLI, the app, sweeps and batches (usable as a decorator).

    Raises:
        ConfigurationError: not a Controller subclass, no name, or a name another law has.
    """
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise ConfigurationError(f"{cls!r} is not a Controller subclass")
    if not cls.name:
        raise ConfigurationError(f"{cls.__name__} has no name (set the class attribute name)")
    other = dict.get(CONTROLLERS, cls.name)
    if other is not None and other is not cls and other.__qualname__ != cls.__qualname__:
        raise ConfigurationError(f"law name {cls.name!r} is taken by {other.__module__}.{other.__qualname__}")
    dict.__setitem__(CONTROLLERS, cls.name, cls)
    return cls


def _load(spec: str) -> type[Controller]:
    module, _, attribute = spec.strip().partition(":")
    if not (module and attribute):
        raise ConfigurationError(f"{LAWS_VARIABLE} entry {spec!r} must read module:Class")
    try:
        return getattr(importlib.import_module(module), attribute)
    except (ImportError, AttributeError) as error:
        raise ConfigurationError(f"{LAWS_VARIABLE} entry {spec!r}: {error}") from None


def _register_plugins() -> None:
    """Register the laws named by entry points (group ``telemanip.laws``) and by ``$TELEMANIP_LAWS``."""
    for entry in metadata.entry_points(group="telemanip.laws"):
        register_controller(entry.load())
    for spec in filter(str.strip, os.environ.get(LAWS_VARIABLE, "").split(",")):
        register_controller(_load(spec))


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


def batch_controller(controllers: Sequence[Controller], dynamics: Dynamics | None = None) -> Controller:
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
    "DEFAULT_CONTROLLER",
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
    "register_controller",
]
