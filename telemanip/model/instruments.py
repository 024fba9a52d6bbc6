"""Two laparoscopic instruments through their own ports: the tools, where the ports sit, and their limits.

The instruments are straight 5 mm graspers of a standard working length (:data:`WORKING_LENGTH`,
the 33 cm of the common 5 mm laparoscopic instrument), with jaws that open to
:data:`MAX_JAW_ANGLE`. They are kinematic: the surgeon's hands hold them, so each tip goes where
its hand puts it, within its port's limits. Through a port a straight tool has four degrees of
freedom: it pivots about the port (two), inserts along its shaft and rolls about it; the jaw is a
fifth. Its pose follows from the tip position and the roll alone: the shaft runs from the port's
pivot to the tip.

**Port placement** follows the four-port laparoscopic cholecystectomy (the "American" technique:
a camera port at the umbilicus, a 10 mm epigastric port just below the xiphoid and right of the
midline for the surgeon's right hand, a 5 mm port in the right midclavicular line below the costal
margin for the left hand, and a 5 mm anterior-axillary port for the assistant's fundus retractor;
Hassler et al., *Laparoscopic Cholecystectomy*, StatPearls, NCBI Bookshelf NBK448145). The scope's
port is our umbilical one (the trocar frame's origin; x towards the head, y to the patient's right,
z into the patient). The two working ports are placed on this abdomen's wall at
:data:`PORT_SKIN_POINTS` (their x, y on the skin [m]); each pivot lies as deep in the wall as the
scope's (20 mm above the inner wall surface, measured along the wall's normal). The fourth port
carries no modelled tool. Each port's cannula is aimed at :data:`PORT_AIM`, the middle of the work
region under the liver's free edge.

**Limits** (each named when it acts, as the scope's are): the insertion depth from the pivot
(:attr:`InstrumentPort.min_depth`: the jaws clear the cannula inside the cavity;
:attr:`InstrumentPort.max_depth`: the working length less what stays outside the pivot, the
handle and the cannula's head), the shaft's angle from the cannula's axis (the wall lets a port
pivot about :data:`MAX_PORT_ANGLE_DEG`), and the tip's box: the virtual fixture's grid covers
only it, so a tip outside it would be unprotected.

Not modelled, and said so: the shafts are not checked against tissue (in the operation the
assistant's grasper lifts the liver's edge cranially, which this fixed anatomy does not do), and
the tools have no dynamics.
"""

import math
from dataclasses import dataclass, field

import numpy as np

from telemanip.errors import ConfigurationError
from telemanip.model.anatomy import Anatomy
from telemanip.model.distance_grid import WORKSPACE_HIGH, WORKSPACE_LOW
from telemanip.model.rotations import cross3

#: Shaft diameter [m] (a 5 mm instrument).
SHAFT_DIAMETER = 0.005
#: Working length of the shaft [m] (the common 5 mm laparoscopic instrument's 33 cm).
WORKING_LENGTH = 0.33
#: Length of each jaw [m].
JAW_LENGTH = 0.016
#: Widest jaw opening [rad] (60 deg between the jaws).
MAX_JAW_ANGLE = math.radians(60.0)
#: Length of the instrument kept outside the pivot at full insertion [m] (cannula head and handle's nose).
OUTSIDE_AT_FULL_INSERTION = 0.08
#: Shallowest insertion [m]: the jaws are past the 20 mm wall and clear of the cannula's tip.
MIN_INSERTION = 0.04
#: Largest angle of a shaft from its cannula's axis [deg] (the abdominal wall's give).
MAX_PORT_ANGLE_DEG = 40.0
#: Depth of a pivot above the inner wall surface [m] (as the scope's trocar point).
PIVOT_DEPTH_IN_WALL = 0.02
#: Where the two working ports' cannulas point (trocar frame) [m]: in the free space under the liver's
#: free edge, 35 mm ahead of the scope's home tip (18 mm from the nearest tissue).
PORT_AIM = np.array([0.0, 0.0, 0.135])

#: The arms, in dVRK's names: PSM1 is the surgeon's right hand, PSM2 the left.
INSTRUMENT_NAMES = ("PSM1", "PSM2")

#: Each working port's point on the skin, (x, y) in the trocar frame [m], and what it is.
PORT_SKIN_POINTS = {
    "PSM1": ((0.12, 0.015), "epigastric port, just right of the midline (surgeon's right hand)"),
    "PSM2": ((0.08, 0.075), "right midclavicular port below the costal margin (surgeon's left hand)"),
}


@dataclass(frozen=True, eq=False)
class InstrumentPort:
    """A port and the instrument through it.

    Attributes:
        name: the arm's name (``PSM1``, ``PSM2``).
        description: where the port is, in words.
        pivot: the pivot point in the wall, trocar frame [m].
        axis: unit direction of the cannula, into the patient.
        min_depth: shallowest insertion of the tip from the pivot [m].
        max_depth: deepest insertion [m].
        max_angle_deg: largest angle of the shaft from the cannula's axis [deg].
        box_low: lower corner of the box the tip stays in (the fixture's grid) [m].
        box_high: its upper corner [m].
    """

    name: str
    description: str
    pivot: np.ndarray
    axis: np.ndarray
    min_depth: float = MIN_INSERTION
    max_depth: float = WORKING_LENGTH - OUTSIDE_AT_FULL_INSERTION
    max_angle_deg: float = MAX_PORT_ANGLE_DEG
    box_low: np.ndarray = field(default_factory=WORKSPACE_LOW.copy)
    box_high: np.ndarray = field(default_factory=WORKSPACE_HIGH.copy)

    def __post_init__(self) -> None:
        if not (0.0 < self.min_depth < self.max_depth <= WORKING_LENGTH):
            raise ConfigurationError(
                f"{self.name}: insertion {self.min_depth!r}-{self.max_depth!r} m needs "
                f"0 < min < max <= the working length {WORKING_LENGTH} m"
            )
        if not (0.0 < self.max_angle_deg < 90.0):
            raise ConfigurationError(f"{self.name}: port angle limit {self.max_angle_deg!r} deg must lie in (0, 90)")

    def limit(self, tip: np.ndarray) -> tuple[np.ndarray, tuple[str, ...]]:
        """The nearest allowed tip to ``tip`` [m] (checked in this order: angle, depth, box), and the limits that acted.

        Limit names: ``port_angle``, ``insertion``, ``box``.
        """
        tip = np.asarray(tip, float)
        acted = []
        offset = tip - self.pivot
        depth = float(np.linalg.norm(offset))
        direction = offset / depth if depth > 1e-12 else self.axis.copy()
        along = float(direction @ self.axis)
        limit = math.radians(self.max_angle_deg)
        if along < math.cos(limit):
            across = direction - along * self.axis
            norm = float(np.linalg.norm(across))
            across = across / norm if norm > 1e-12 else _perpendicular(self.axis)
            direction = math.cos(limit) * self.axis + math.sin(limit) * across
            acted.append("port_angle")
        if not self.min_depth <= depth <= self.max_depth:
            depth = min(max(depth, self.min_depth), self.max_depth)
            acted.append("insertion")
        limited = self.pivot + depth * direction if acted else tip  # a tip inside passes as it came
        boxed = np.minimum(np.maximum(limited, self.box_low), self.box_high)
        if not np.array_equal(boxed, limited):
            acted.append("box")
        return boxed, tuple(acted)

    def pose(self, tip: np.ndarray, roll: float = 0.0) -> np.ndarray:
        """4x4 pose of the tip frame in the trocar frame: z along the shaft out of the tool, x the jaws' hinge.

        Args:
            tip: tip position [m].
            roll: roll about the shaft [rad], from the trocar's x axis carried across the shaft.
        """
        tip = np.asarray(tip, float)
        z = tip - self.pivot
        z = z / math.sqrt(float(z @ z))
        x0 = np.array([1.0, 0.0, 0.0]) - z[0] * z
        x0 = x0 / math.sqrt(float(x0 @ x0))
        y0 = cross3(z, x0)
        x = math.cos(roll) * x0 + math.sin(roll) * y0
        pose = np.eye(4)
        pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = x, cross3(z, x), z, tip
        return pose


def _perpendicular(axis: np.ndarray) -> np.ndarray:
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    across = helper - (helper @ axis) * axis
    return across / np.linalg.norm(across)


def inner_wall_point(anatomy: Anatomy, x: float, y: float) -> np.ndarray:
    """Where the line through (x, y) along z first enters the gas space: the inner wall's surface [m].

    Found by bisection on the wall's exact inside test, to 1 um.
    """
    wall = anatomy.tissue("abdominal_wall")
    low, high = -0.05, 0.1  # above the skin everywhere; the cavity's middle height, inside it under every port
    if not bool(wall.contains(np.array([[x, y, high]]))[0]):
        raise ConfigurationError(f"the skin point ({1e3 * x:.0f}, {1e3 * y:.0f}) mm lies beyond the cavity")
    while high - low > 1e-6:
        middle = 0.5 * (low + high)
        if bool(wall.contains(np.array([[x, y, middle]]))[0]):
            high = middle
        else:
            low = middle
    return np.array([x, y, high])


def place_ports(anatomy: Anatomy, aim: np.ndarray = PORT_AIM) -> tuple[InstrumentPort, InstrumentPort]:
    """The two working ports on this abdomen's wall (PSM1, PSM2), aimed at ``aim`` [m]."""
    wall = anatomy.tissue("abdominal_wall")
    ports = []
    for name in INSTRUMENT_NAMES:
        (x, y), description = PORT_SKIN_POINTS[name]
        inner = inner_wall_point(anatomy, x, y)
        # the wall's normal there: the faces of the cavity's mesh point into the cavity
        _, _, face = wall.mesh.nearest.on_surface(inner[None])
        inward = np.asarray(wall.mesh.face_normals[int(face[0])], float)
        pivot = inner - PIVOT_DEPTH_IN_WALL * inward
        axis = np.asarray(aim, float) - pivot
        ports.append(InstrumentPort(name, description, pivot, axis / np.linalg.norm(axis)))
    return ports[0], ports[1]
