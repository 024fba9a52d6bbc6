"""The two instruments in a session: each hand's target through its port's limits, the fixture and a hand's speed.

An instrument is kinematic (:mod:`telemanip.model.instruments`): its tip follows its target.
Every target goes, in order, through

1. the check that it is finite (anything else is refused, nothing moves),
2. the port's limits (angle from the cannula, insertion depth, the fixture's box), clamped, the
   limit named in :attr:`InstrumentArm.limits_acted`,
3. the virtual fixture: a target closer to tissue than the margin is pushed out to it, as the
   scope's is (:attr:`InstrumentArm.fixture_acting`);

and then the tip moves towards it at most at :data:`MAX_HAND_SPEED`, each step's tip projected
by the fixture again, so a tip never passes through tissue on its way. A tip at rest costs the
loop nothing. Commands are accepted from any thread (the whole target is swapped at once); the
tips move in the loop's thread (:meth:`Instruments.step`).
"""

import math

import numpy as np

from telemanip.engine.fixture import VirtualFixture
from telemanip.errors import ConfigurationError
from telemanip.model.instruments import INSTRUMENT_NAMES, MAX_JAW_ANGLE, PORT_AIM, InstrumentPort, place_ports

#: Fastest an instrument tip moves [m/s] (a surgeon's quick transport of a laparoscopic tool).
MAX_HAND_SPEED = 0.15

#: The two tips start this far apart about the ports' aim point, across the patient (y): the right
#: hand's tool (PSM1) on the patient's left of it, the left hand's (PSM2) on the right [m]. From the
#: scope's home pose both are in the picture, half way to the field stop.
START_SPREAD = 0.024


class InstrumentArm:
    """One instrument, held by one hand.

    Args:
        port: its port.
        fixture: the patient's virtual fixture (its margin and switch are the scope's).
        start: the tip's starting position, trocar frame [m] (limited and projected first).
    """

    def __init__(self, port: InstrumentPort, fixture: VirtualFixture, start: np.ndarray) -> None:
        self.port = port
        self.fixture = fixture
        self.roll = 0.0
        self.jaw = 0.0
        self.limits_acted: tuple[str, ...] = ()
        self.fixture_acting = False
        self._target = self._checked(start)
        self.tip = self._target.copy()

    @property
    def name(self) -> str:
        return self.port.name

    @property
    def target(self) -> np.ndarray:
        """Where the tip is going, after limits and fixture [m]."""
        return self._target

    def _checked(self, position) -> np.ndarray:
        try:
            p = np.asarray(position, float)
        except (TypeError, ValueError):
            p = np.full(1, np.nan)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ConfigurationError(f"{self.name} target {position!r} must be three finite numbers [m]")
        limited, acted = self.port.limit(p)
        self.limits_acted = acted
        if self.fixture.enabled:
            result = self.fixture.project(limited)
            self.fixture_acting = result.acted
            limited = result.point
        else:
            self.fixture_acting = False
        return limited

    def set_target(self, position, roll: float | None = None, jaw: float | None = None) -> tuple[str, ...]:
        """Send the tip towards ``position`` [m, trocar frame]; returns the limits that acted.

        Args:
            position: the hand's tip target.
            roll: the roll about the shaft [rad] (kept if None).
            jaw: the jaw opening [rad], clamped to [0, 60 deg] (kept if None).

        Raises:
            ConfigurationError: a value that is not finite; nothing moves then.
        """
        for value, what in ((roll, "roll"), (jaw, "jaw")):
            if value is not None and not (isinstance(value, int | float) and math.isfinite(value)):
                raise ConfigurationError(f"{self.name} {what} {value!r} must be a finite number [rad]")
        self._target = self._checked(position)
        acted = self.limits_acted
        if roll is not None:
            self.roll = float(roll)
        if jaw is not None:
            clamped = min(max(float(jaw), 0.0), MAX_JAW_ANGLE)
            if clamped != jaw:
                acted = (*acted, "jaw")
                self.limits_acted = acted
            self.jaw = clamped
        return acted

    def step(self, dt: float) -> None:
        """Move the tip towards the target for ``dt`` [s], at most at :data:`MAX_HAND_SPEED`."""
        target = self._target
        offset = target - self.tip
        distance = math.sqrt(float(offset @ offset))
        if distance == 0.0:
            return
        reach = MAX_HAND_SPEED * dt
        if distance <= reach:
            self.tip = target
            return
        tip = self.tip + offset * (reach / distance)
        if self.fixture.enabled:
            # the straight line may cut a corner of tissue: project the step, then keep it within the
            # speed along the chord to the projected point (both ends clear; on a surface of 15 mm
            # radius a 1.5 mm chord dips 0.02 mm, inside the fixture's stated 0.25 mm error)
            tip = self.fixture.project(tip).point
            step = tip - self.tip
            length = math.sqrt(float(step @ step))
            if length > reach:
                tip = self.tip + step * (reach / length)
        self.tip = tip

    def pose(self) -> np.ndarray:
        """4x4 tip pose in the trocar frame (z along the shaft, x the jaws' hinge)."""
        return self.port.pose(self.tip, self.roll)


class Instruments:
    """Both instruments of a patient (``PSM1``, the right hand; ``PSM2``, the left).

    Args:
        ports: the two ports (from :func:`~telemanip.model.instruments.place_ports`).
        fixture: the patient's virtual fixture.
    """

    def __init__(self, ports: tuple[InstrumentPort, InstrumentPort], fixture: VirtualFixture) -> None:
        self.arms = {}
        for port, side in zip(ports, (-1.0, 1.0), strict=True):
            start = PORT_AIM + np.array([0.0, side * 0.5 * START_SPREAD, 0.0])
            self.arms[port.name] = InstrumentArm(port, fixture, start)

    @classmethod
    def of_patient(cls, patient) -> "Instruments":
        """The two instruments through the ports placed on ``patient``'s wall."""
        return cls(place_ports(patient.anatomy), patient.fixture)

    def __getitem__(self, name: str) -> InstrumentArm:
        if name not in self.arms:
            raise ConfigurationError(f"no instrument {name!r}; known: {', '.join(INSTRUMENT_NAMES)}")
        return self.arms[name]

    def tips(self) -> tuple[np.ndarray, np.ndarray]:
        """The two tips (PSM1, PSM2), trocar frame [m]."""
        return self.arms["PSM1"].tip, self.arms["PSM2"].tip

    def step(self, dt: float) -> None:
        """Move both tips for ``dt`` [s] (the loop's thread)."""
        for arm in self.arms.values():
            arm.step(dt)

    def limits_acted(self) -> tuple[str, ...]:
        """Every instrument limit acting now, e.g. ``PSM1 insertion``."""
        named = [f"{arm.name} {limit}" for arm in self.arms.values() for limit in arm.limits_acted]
        return tuple(named) + tuple(f"{arm.name} fixture" for arm in self.arms.values() if arm.fixture_acting)
