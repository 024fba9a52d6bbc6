"""Inverse and forward dynamics of one robot for N joint states at once (pinocchio's ``*InParallel``).

Batches are (6, N) arrays, one column per trial. pinocchio reads them without a copy
when they are column-major (Fortran order: each trial's 6-vector contiguous); a
row-major array is copied first, 1.5-8x slower (DESIGN.md section 7). Their own return
value is row-major, so results are written into fresh column-major arrays instead: states
integrated from them stay column-major step after step. A
``pin.ModelPool`` holds one model and workspace per *thread*, not per trial, so every
trial of a batch shares this one robot: the nominal model of the controllers, or one
true robot (one uncertainty draw) of the plants.

``abaInParallel`` runs pinocchio's ABA in its WORLD convention; ``pin.aba`` defaults to
LOCAL, which differs by about 1e-15 relative, so the single-trial code (plant, observer) passes
:data:`~telemanip.model.robot.ABA_CONVENTION` (WORLD) and gets the same bits.
"""

import numpy as np
import pinocchio as pin

from telemanip.errors import ConfigurationError
from telemanip.model.robot import Robot


def column_major(shape: tuple[int, int]) -> np.ndarray:
    """A zeroed (rows, N) array in the memory order pinocchio's parallel algorithms read without a copy."""
    return np.zeros(shape, order="F")


def _as_batch(result: np.ndarray, like: np.ndarray) -> np.ndarray:
    """pinocchio returns a batch of one as a plain vector: give it back its (6, 1) shape."""
    return result if result.ndim == 2 else result.reshape(like.shape)


class BatchDynamics:
    """Batched ``rnea``, ``aba`` and gravity of one robot.

    Args:
        robot: the robot every trial of the batch shares.
        threads: OpenMP threads pinocchio may use (1: one core).
    """

    def __init__(self, robot: Robot, threads: int = 1) -> None:
        if not (isinstance(threads, int) and threads >= 1):
            raise ConfigurationError(f"threads {threads!r} must be a positive integer")
        self.robot = robot
        self.threads = threads
        self.pool = pin.ModelPool(robot.model, threads)
        self.nv = robot.model.nv

    def rnea(self, q: np.ndarray, v: np.ndarray, a: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """M(q) a + N(q, v) per column [N m], armature included, no friction.

        Args:
            q: (6, N) joint angles [rad].
            v: (6, N) joint velocities [rad/s].
            a: (6, N) joint accelerations [rad/s^2].
            out: (6, N) column-major array to write into; a new one if None.
        """
        if out is None:  # a fresh column-major result: pinocchio's own return is row-major
            out = np.empty(q.shape, order="F")
        pin.rneaInParallel(self.threads, self.pool, q, v, a, out)
        return out

    def aba(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Joint accelerations M(q)^-1 (tau - N(q, v)) per column [rad/s^2].

        Args:
            q: (6, N) joint angles [rad].
            v: (6, N) joint velocities [rad/s].
            tau: (6, N) joint torques [N m].
            out: (6, N) column-major array to write into; a new one if None.
        """
        if out is None:  # a fresh column-major result, so the states integrated from it stay column-major
            out = np.empty(q.shape, order="F")
        pin.abaInParallel(self.threads, self.pool, q, v, tau, out)
        return out

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity torque g(q) per column [N m] (rnea at rest)."""
        zero = column_major(q.shape)
        return _as_batch(pin.rneaInParallel(self.threads, self.pool, q, zero, zero), q)
