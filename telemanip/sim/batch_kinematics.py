"""Tip position and trocar (RCM) error for N joint states at once.

The PyPI pinocchio wheel has no batched forward kinematics, so the chain is walked
here with numpy on (6, M) arrays, from the tip back to the base: for joint i with
fixed placement (R_i, p_i) in its parent and a revolute motion about its own z,

    x_parent = R_i Rz(q_i) x_child + p_i      (a point)
    z_parent = R_i Rz(q_i) z_child            (a direction)

The placements are read from the pinocchio model, so this is the model pinocchio
integrates, not a second description of the arm; a test checks the result against
``framesForwardKinematics`` and :meth:`TrocarKinematics.tip_and_rcm` to 1e-12.

It pays off on many states per call: the metrics buffer a chunk of steps of every
trial and evaluate them together, so a few dozen numpy calls cover thousands of states.
"""

import numpy as np

from telemanip.errors import ConfigurationError
from telemanip.model.robot import Robot
from telemanip.model.trocar import Trocar


class BatchTipKinematics:
    """Vectorised tip pose and RCM error of a serial arm of revolute-z joints.

    Args:
        robot: the robot whose model gives the joint placements (the nominal one for metrics).
        trocar: the incision point and the trocar frame the tip is reported in.
        frame: the frame whose origin and z axis are the tip and the shaft direction.

    Raises:
        ConfigurationError: the model is not a serial chain of revolute-z joints.
    """

    def __init__(self, robot: Robot, trocar: Trocar, frame: str = "tip") -> None:
        model = robot.model
        for i in range(1, model.njoints):
            if model.joints[i].shortname() != "JointModelRZ" or model.parents[i] != i - 1:
                raise ConfigurationError(
                    f"batched kinematics needs a serial chain of revolute-z joints; joint {i} is "
                    f"{model.joints[i].shortname()} with parent {model.parents[i]}"
                )
        tip = model.frames[robot.frame_id(frame)]
        if tip.parentJoint != model.njoints - 1:
            raise ConfigurationError(f"frame {frame!r} must sit on the last joint, not joint {tip.parentJoint}")
        self.nq = model.nq
        self._rotations = [model.jointPlacements[i].rotation.copy() for i in range(1, model.njoints)]
        self._translations = [model.jointPlacements[i].translation.copy()[:, None] for i in range(1, model.njoints)]
        # the tip point and the shaft direction in the last joint's frame, side by side
        self._start = np.column_stack([tip.placement.translation, tip.placement.rotation[:, 2]])
        self._origin = trocar.origin.copy()[:, None]
        self._to_trocar = trocar.pose[:3, :3].T.copy()

    def tip_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tip position [m] and shaft direction (the tip frame's z), world frame, per column.

        Args:
            q: (6, M) joint angles [rad].

        Returns:
            (3, M) positions and (3, M) unit directions.
        """
        q = np.asarray(q, float)
        if q.ndim != 2 or q.shape[0] != self.nq:
            raise ConfigurationError(f"joint batch must be ({self.nq}, M), got shape {q.shape}")
        m = q.shape[1]
        cos, sin = np.cos(q), np.sin(q)
        # v[:, 0] is the point, v[:, 1] the direction, each (3, M)
        v = np.broadcast_to(self._start[:, :, None], (3, 2, m))
        for i in range(self.nq - 1, -1, -1):
            c, s = cos[i], sin[i]
            x, y = v[0], v[1]
            u = np.stack([c * x - s * y, s * x + c * y, v[2]])
            v = (self._rotations[i] @ u.reshape(3, 2 * m)).reshape(3, 2, m)
            v[:, 0] += self._translations[i]
        return v[:, 0], v[:, 1]

    def tip_and_rcm(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tip position in the trocar frame [m] and RCM error [m] per column.

        Args:
            q: (6, M) joint angles [rad].

        Returns:
            (3, M) tip positions and (M,) distances of the trocar point from the shaft line.
        """
        tip, z = self.tip_pose(q)
        d = tip - self._origin
        # the part of (tip - trocar) across the shaft, as the single-trial metric computes it
        lateral = d - (d * z).sum(axis=0) * z
        return self._to_trocar @ d, np.sqrt((lateral * lateral).sum(axis=0))
