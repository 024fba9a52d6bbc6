"""Closed-form inverse kinematics of the PUMA 560 (spherical wrist), on the seed's branch.

The arm is the standard-DH PUMA 560 of :mod:`telemanip.model.puma560_parameters`
(``T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``, no joint offsets; the URDF is
built from the same numbers and ``tests/model/test_puma_ik.py`` checks the two agree).
Frames 4, 5 and 6 share their origin, the wrist centre ``w``; the endoscope tip sits
at ``w + tip_z z6`` and the tool frame has the rotation of DH frame 6.

Position (Paul and Zhang 1986; Craig ch. 4). In the base frame

* ``w_xy = Rz(theta1) (u, -d3)`` with ``u = a2 c2 + a3 c23 - d4 s23``: two shoulder
  branches, ``u = +-sqrt(|w_xy|^2 - d3^2)``;
* ``(u, w_z - d1) = a2 (c2, s2) + L3 (cos(theta2 + theta3 + phi), sin(...))`` with
  ``L3 = |(a3, d4)|`` and ``phi = atan2(d4, a3)``: a planar two-link arm, two elbow
  branches, the sign of ``sin(theta3 + phi)``.

Orientation. ``R36 = R03^T R06 = Rz(theta4) Rx(pi/2) Rz(theta5) Rx(-pi/2) Rz(theta6)``,
whose third column is ``(-c4 s5, -s4 s5, c5)`` and third row ``(s5 c6, -s5 s6, c5)``: two
wrist branches, the sign of ``sin(theta5)``. ``R03`` comes from pinocchio (forward
kinematics is not re-written here).

The branch (shoulder, elbow, wrist signs) is read off the seed, and every angle is
unwrapped to the 2 pi copy nearest the seed: a continuation never jumps branch.
"""

import math
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from telemanip.model import puma560_parameters as P
from telemanip.model.robot import Robot

_TWO_PI = 2.0 * math.pi


class Branch(NamedTuple):
    """Signs that pick one of the eight PUMA solutions (+1 or -1 each).

    Attributes:
        shoulder: sign of ``u``, the wrist centre's reach in the arm's plane.
        elbow: sign of ``sin(theta3 + phi)``.
        wrist: sign of ``sin(theta5)`` (the flip).
    """

    shoulder: float
    elbow: float
    wrist: float


def _sign(x: float) -> float:
    return 1.0 if x >= 0.0 else -1.0


def _nearest(angle: float, seed: float) -> float:
    """The 2 pi copy of ``angle`` nearest ``seed`` [rad]."""
    return angle + _TWO_PI * round((seed - angle) / _TWO_PI)


class PumaInverseKinematics:
    """Joints for a wrist-centre position and a tool rotation, on a seed's branch.

    Args:
        robot: the PUMA 560 model (its pinocchio model gives ``R03``).
    """

    def __init__(self, robot: Robot) -> None:
        self._model = robot.model
        self._data = robot.model.createData()  # our own workspace
        self._joint4 = robot.model.getJointId("joint4")  # its frame is DH frame 3 turned by theta4
        self._d1, _, self._d3, self._d4 = P.DH_D[:4]
        self._a2, self._a3 = P.DH_A[1], P.DH_A[2]
        self._L3 = math.hypot(self._a3, self._d4)
        self._phi = math.atan2(self._d4, self._a3)
        self._q3 = np.zeros(6)

    def branch(self, q: np.ndarray | list[float]) -> Branch:
        """The branch joints ``q`` [rad] lie on."""
        _, q2, q3, _, q5, _ = q.tolist() if isinstance(q, np.ndarray) else q
        q23 = q2 + q3
        u = self._a2 * math.cos(q2) + self._a3 * math.cos(q23) - self._d4 * math.sin(q23)
        return Branch(_sign(u), _sign(math.sin(q3 + self._phi)), _sign(math.sin(q5)))

    def arm(self, wrist: np.ndarray, branch: Branch, seed: list[float]) -> tuple[float, float, float] | None:
        """theta1..3 [rad] that put the wrist centre at ``wrist`` (base frame [m]), or None if out of reach.

        Args:
            wrist: wrist centre, base frame [m].
            branch: shoulder and elbow signs (the wrist sign is not used).
            seed: joints whose 2 pi copies are kept [rad].
        """
        wx, wy, wz = wrist.tolist()  # one copy out: indexing numpy element by element costs more
        reach2 = wx * wx + wy * wy - self._d3 * self._d3
        if reach2 < 0.0:  # inside the cylinder the shoulder offset sweeps
            return None
        u = branch.shoulder * math.sqrt(reach2)
        v = wz - self._d1
        a2, L3 = self._a2, self._L3
        cosine = (u * u + v * v - a2 * a2 - L3 * L3) / (2.0 * a2 * L3)
        if not -1.0 <= cosine <= 1.0:  # beyond the stretched or folded arm
            return None
        relative = branch.elbow * math.acos(cosine)  # theta3 + phi
        q1 = math.atan2(wy, wx) - math.atan2(-self._d3, u)
        q2 = math.atan2(v, u) - math.atan2(L3 * math.sin(relative), a2 + L3 * math.cos(relative))
        q3 = relative - self._phi
        return _nearest(q1, seed[0]), _nearest(q2, seed[1]), _nearest(q3, seed[2])

    def solve(self, wrist: np.ndarray, rotation: np.ndarray, seed: np.ndarray) -> np.ndarray | None:
        """Joints [rad] with the wrist centre at ``wrist`` [m] and tool rotation ``rotation``, on the seed's branch.

        Args:
            wrist: wrist centre (origin of DH frame 6), base frame [m].
            rotation: rotation of DH frame 6 (the tool) in the base frame.
            seed: joints whose branch and 2 pi copies are kept [rad].

        Returns:
            The joints, or None when the wrist centre is out of the arm's reach. Joint limits
            are not checked here.
        """
        seed = seed.tolist()
        branch = self.branch(seed)
        arm = self.arm(wrist, branch, seed)
        if arm is None:
            return None
        q = self._q3
        q[0], q[1], q[2] = arm
        pin.forwardKinematics(self._model, self._data, q)  # theta4..6 are 0: joint 4's frame is DH frame 3
        # R36 = R03^T R06: only its third column and third row are needed
        x3, y3, z3 = self._data.oMi[self._joint4].rotation.T.tolist()  # DH frame 3's axes
        r06 = rotation.tolist()
        r13 = x3[0] * r06[0][2] + x3[1] * r06[1][2] + x3[2] * r06[2][2]
        r23 = y3[0] * r06[0][2] + y3[1] * r06[1][2] + y3[2] * r06[2][2]
        r33 = z3[0] * r06[0][2] + z3[1] * r06[1][2] + z3[2] * r06[2][2]
        r31 = z3[0] * r06[0][0] + z3[1] * r06[1][0] + z3[2] * r06[2][0]
        r32 = z3[0] * r06[0][1] + z3[1] * r06[1][1] + z3[2] * r06[2][1]
        flip = branch.wrist
        q4 = math.atan2(-flip * r23, -flip * r13)
        q5 = math.atan2(-(math.cos(q4) * r13 + math.sin(q4) * r23), r33)
        q6 = math.atan2(-flip * r32, flip * r31)
        result = np.empty(6)
        result[:3] = arm
        result[3] = _nearest(q4, seed[3])
        result[4] = _nearest(q5, seed[4])
        result[5] = _nearest(q6, seed[5])
        return result
