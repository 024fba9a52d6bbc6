"""The signals that cross layer boundaries: what the reference gives and what the sensors give.

Both are plain named tuples so that trocar kinematics, the plant, the controllers and the
loop can all import them from here, below every one of them.
"""

from typing import NamedTuple

import numpy as np


class JointReference(NamedTuple):
    """A joint-space reference sample: what the controller tracks.

    Attributes:
        q: joint angles [rad].
        qd: joint velocities [rad/s].
        qdd: joint accelerations [rad/s^2].
        tip: desired tip position in the trocar frame [m].
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tip: np.ndarray


class Measurement(NamedTuple):
    """What a controller sees of the robot at one control instant.

    Attributes:
        t: time [s].
        q: measured joint angles [rad].
        qd: measured joint velocities [rad/s].
    """

    t: float
    q: np.ndarray
    qd: np.ndarray
