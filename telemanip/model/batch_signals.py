"""The signals of a batch of trials: the same fields as :mod:`telemanip.model.signals`, one column per trial.

Joint quantities are (6, N) arrays, tip positions (3, N); a reference shared by every
trial may be a (6, 1) column that broadcasts. Column-major (6, N) arrays go to
pinocchio's parallel algorithms without a copy.
"""

from typing import NamedTuple

import numpy as np


class BatchJointReference(NamedTuple):
    """Joint-space reference samples of N trials.

    Attributes:
        q: (6, N) joint angles [rad].
        qd: (6, N) joint velocities [rad/s].
        qdd: (6, N) joint accelerations [rad/s^2].
        tip: (3, N) desired tip positions in the trocar frame [m].
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tip: np.ndarray


class BatchMeasurement(NamedTuple):
    """What the controllers of N trials see at one control instant (all trials share the clock).

    Attributes:
        t: time [s].
        q: (6, N) measured joint angles [rad].
        qd: (6, N) measured joint velocities [rad/s].
    """

    t: float
    q: np.ndarray
    qd: np.ndarray
