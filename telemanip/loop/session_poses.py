"""The poses a session log writes for its rows: link rotations, tip and RCM error, for every row.

A session log turns every logged joint vector into the link transforms of ``/tf`` and the tip
and RCM error of ``/tip``. The kinematics is pinocchio's, one joint vector at a time
(``forwardKinematics`` and the tip frame's placement: the project never writes again what
pinocchio computes); what numpy does here over every row at once is only the trocar
geometry that :meth:`~telemanip.model.trocar_kinematics.TrocarKinematics.tip_and_rcm` does for one pose,
and the rotations' quaternions (the standard conversion, checked against pinocchio's
``SE3ToXYZQUAT`` in ``tests/loop/test_session_poses.py``).

What pinocchio's kinematics costs a row here is in docs/app.md (``tools/bench_session_log.py``).
"""

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from telemanip.model.trocar_kinematics import TrocarKinematics


def quaternions_xyzw(rotations: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of rotation matrices ``(n, 3, 3)``: ``(n, 4)``.

    The branch of each is the one pinocchio (Eigen) takes: the trace's if it is positive, else
    the largest diagonal entry's, so the sign of each quaternion is pinocchio's too.
    """
    m = np.asarray(rotations, float)
    n = len(m)
    out = np.empty((n, 4))
    trace = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    positive = trace > 0
    t = np.sqrt(trace[positive] + 1.0)
    out[positive, 3] = 0.5 * t
    t = 0.5 / t
    out[positive, 0] = (m[positive, 2, 1] - m[positive, 1, 2]) * t
    out[positive, 1] = (m[positive, 0, 2] - m[positive, 2, 0]) * t
    out[positive, 2] = (m[positive, 1, 0] - m[positive, 0, 1]) * t
    # otherwise from the largest diagonal entry (the first of equal ones, as Eigen picks it)
    largest = np.where(m[:, 1, 1] > m[:, 0, 0], 1, 0)
    largest = np.where(m[:, 2, 2] > m[np.arange(n), largest, largest], 2, largest)
    for i in range(3):
        rows = ~positive & (largest == i)
        j, k = (i + 1) % 3, (i + 2) % 3
        r = m[rows]
        t = np.sqrt(r[:, i, i] - r[:, j, j] - r[:, k, k] + 1.0)
        out[rows, i] = 0.5 * t
        t = 0.5 / t
        out[rows, 3] = (r[:, k, j] - r[:, j, k]) * t
        out[rows, j] = (r[:, j, i] + r[:, i, j]) * t
        out[rows, k] = (r[:, k, i] + r[:, i, k]) * t
    return out


@dataclass(frozen=True)
class SessionPoses:
    """The link rotations of ``n`` joint vectors, the tip in the trocar frame and the RCM error.

    Attributes:
        link_rotations: ``liMi`` rotations, joint 1 to the last, ``(joints, n, 3, 3)``.
        tip: tip position in the trocar frame [m], ``(n, 3)``.
        rcm_error: distance from the trocar point to the shaft line [m], ``(n,)``.
    """

    link_rotations: np.ndarray
    tip: np.ndarray
    rcm_error: np.ndarray


def session_poses(kinematics: TrocarKinematics, q: np.ndarray) -> SessionPoses:
    """Forward kinematics of the rows of ``q`` [rad], ``(n, nq)``, by pinocchio one row at a time."""
    model = kinematics.robot.model
    data = model.createData()
    tip_id = model.getFrameId("tip")
    q = np.asarray(q, float)
    n, joints = len(q), model.njoints - 1
    rotations = np.empty((joints, n, 3, 3))
    tip_rotation, tip_position = np.empty((n, 3, 3)), np.empty((n, 3))
    for k in range(n):
        pin.forwardKinematics(model, data, q[k])
        for i in range(joints):
            rotations[i, k] = data.liMi[i + 1].rotation
        tip = pin.updateFramePlacement(model, data, tip_id)
        tip_rotation[k], tip_position[k] = tip.rotation, tip.translation
    # TrocarKinematics.tip_and_rcm, over every row
    d = tip_position - kinematics.trocar.origin
    z = tip_rotation[:, :, 2]
    along = np.einsum("ij,ij->i", d, z)
    rcm = np.linalg.norm(d - along[:, None] * z, axis=1)
    tip = d @ kinematics.trocar.pose[:3, :3]  # the trocar frame: R^T d, for each row
    return SessionPoses(rotations, tip, rcm)
