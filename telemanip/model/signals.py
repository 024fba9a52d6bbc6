"""The signals that cross layer boundaries: what the reference gives and what the sensors give.

Both are plain named tuples so that trocar kinematics, the plant, the controllers and the
loop can all import them from here, below every one of them.

One trial's joint quantities are (6,) arrays and its tip position (3,); a batch of N trials
carries the same fields with one column per trial: (6, N) and (3, N) arrays (a reference
every trial shares may be a (6, 1) column that broadcasts). Column-major (6, N) arrays go
to pinocchio's parallel algorithms without a copy.
"""

from typing import NamedTuple

import numpy as np


class JointReference(NamedTuple):
    """A joint-space reference sample: what the controller tracks.

    Attributes:
        q: joint angles [rad], (6,) or (6, N).
        qd: joint velocities [rad/s].
        qdd: joint accelerations [rad/s^2].
        tip: desired tip position in the trocar frame [m], (3,) or (3, N).
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tip: np.ndarray


class Measurement(NamedTuple):
    """What a controller sees of the robot at one control instant (a batch's trials share the clock).

    Attributes:
        t: time [s].
        q: measured joint angles [rad], (6,) or (6, N).
        qd: measured joint velocities [rad/s].
    """

    t: float
    q: np.ndarray
    qd: np.ndarray
