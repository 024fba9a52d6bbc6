"""The poses a session log writes for its rows: link transforms, tip and RCM error, every row at once.

A session log turns every logged joint vector into the link transforms of ``/tf`` and the tip
and RCM error of ``/tip``. Through pinocchio, one vector at a time (the log's writer did so),
that cost 20-40 us a row on this machine (forward kinematics, then one ``SE3ToXYZQUAT`` per
link); here the arithmetic runs over every row at once (numpy), in the order pinocchio 4's
Eigen kernels use, so the link placements, their products and their quaternions come out
identical, bit for bit (``tests/loop/test_session_poses.py`` checks it against pinocchio on
random configurations). One pose at a time stays with :mod:`telemanip.model.rotations` and
:class:`~telemanip.model.trocar.TrocarKinematics`; this is the log's own computation:

* a revolute joint about z (the PUMA's six): ``liMi = placement * Rz(q)``, the rotation's
  columns ``c0 cos + c1 sin``, ``c1 cos - c0 sin``, ``c2`` (pinocchio's ``TransformRevolute``);
* a product of two placements: rows 0 and 1 of ``R1 R2`` and ``R1 p`` summed left to right
  (Eigen's two-lane packets), row 2 as ``a0 b0 + (a1 b1 + a2 b2)`` (its scalar reduction);
* a quaternion: Eigen's ``Quaternion(Matrix3)``, the trace summed as ``m00 + (m11 + m22)``.

The tip in the trocar frame and the RCM error use dot products that numpy hands to BLAS,
which fuses multiply-adds; summed plainly here they may differ in the last bit or two, at most
a few 1e-16 m on positions under a metre (a handful of roundings of numbers below 1 m).
"""

from dataclasses import dataclass

import numpy as np

from telemanip.errors import ConfigurationError
from telemanip.model.trocar import TrocarKinematics


def _rows01_then_2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Sum over k of ``a[..., i, k] * b[..., k]`` for i = 0, 1, 2, in pinocchio's order."""
    out = np.empty(np.broadcast_shapes(a.shape[:-2], b.shape[:-1]) + (3,))
    for i in (0, 1):
        out[..., i] = a[..., i, 0] * b[..., 0] + a[..., i, 1] * b[..., 1] + a[..., i, 2] * b[..., 2]
    out[..., 2] = a[..., 2, 0] * b[..., 0] + (a[..., 2, 1] * b[..., 1] + a[..., 2, 2] * b[..., 2])
    return out


def compose(
    rotation_a: np.ndarray, translation_a: np.ndarray, rotation_b: np.ndarray, translation_b: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``A * B`` for stacks of placements (rotations ``(..., 3, 3)``, translations ``(..., 3)`` [m])."""
    rotation = np.empty(np.broadcast_shapes(rotation_a.shape, rotation_b.shape))
    for j in range(3):
        rotation[..., :, j] = _rows01_then_2(rotation_a, rotation_b[..., :, j])
    return rotation, _rows01_then_2(rotation_a, translation_b) + translation_a


def quaternions_xyzw(rotations: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of rotation matrices ``(n, 3, 3)``: ``(n, 4)``, as ``quaternion_xyzw`` each."""
    m = rotations
    n = len(m)
    out = np.empty((n, 4))
    trace = m[:, 0, 0] + (m[:, 1, 1] + m[:, 2, 2])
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
    """The link transforms of ``n`` joint vectors, the tip in the trocar frame and the RCM error.

    Attributes:
        link_rotations: ``liMi`` rotations, joint 1 to the last, ``(joints, n, 3, 3)``.
        link_translations: ``liMi`` translations [m], ``(joints, n, 3)``.
        tip: tip position in the trocar frame [m], ``(n, 3)``.
        rcm_error: distance from the trocar point to the shaft line [m], ``(n,)``.
    """

    link_rotations: np.ndarray
    link_translations: np.ndarray
    tip: np.ndarray
    rcm_error: np.ndarray


def session_poses(kinematics: TrocarKinematics, q: np.ndarray) -> SessionPoses:
    """Forward kinematics of the rows of ``q`` [rad], ``(n, nq)``, for a chain of revolute-z joints.

    Raises:
        ConfigurationError: the robot has a joint other than a revolute one about z, or is not a chain.
    """
    model = kinematics.robot.model
    q = np.asarray(q, float)
    n = len(q)
    rotations, translations = [], []
    world_rotation = world_translation = None
    for i in range(1, model.njoints):
        if model.joints[i].shortname() != "JointModelRZ" or model.parents[i] != i - 1:
            raise ConfigurationError(f"the log's poses need a chain of revolute-z joints; joint {i} is not one")
        placement = model.jointPlacements[i]
        r0 = placement.rotation
        c, s = np.cos(q[:, i - 1])[:, None], np.sin(q[:, i - 1])[:, None]
        rotation = np.empty((n, 3, 3))
        rotation[:, :, 0] = r0[:, 0] * c + r0[:, 1] * s
        rotation[:, :, 1] = r0[:, 1] * c - r0[:, 0] * s
        rotation[:, :, 2] = r0[:, 2]
        translation = np.broadcast_to(placement.translation, (n, 3))
        rotations.append(rotation)
        translations.append(translation)
        if world_rotation is None:
            world_rotation, world_translation = rotation, translation.copy()
        else:
            world_rotation, world_translation = compose(world_rotation, world_translation, rotation, translation)
    tip_frame = model.frames[model.getFrameId("tip")]
    if tip_frame.parentJoint != model.njoints - 1:
        raise ConfigurationError("the log's poses need the tip on the last joint")
    tip_rotation, tip_position = compose(
        world_rotation, world_translation, tip_frame.placement.rotation, tip_frame.placement.translation
    )
    # TrocarKinematics.tip_and_rcm, over every row
    d = tip_position - kinematics.trocar.origin
    z = tip_rotation[:, :, 2]
    along = d[:, 0] * z[:, 0] + d[:, 1] * z[:, 1] + d[:, 2] * z[:, 2]
    lateral = d - along[:, None] * z
    rcm = np.sqrt(lateral[:, 0] ** 2 + lateral[:, 1] ** 2 + lateral[:, 2] ** 2)
    r = kinematics.trocar.pose[:3, :3]
    tip = np.stack([d[:, 0] * r[0, j] + d[:, 1] * r[1, j] + d[:, 2] * r[2, j] for j in range(3)], axis=1)
    return SessionPoses(np.array(rotations), np.array(translations), tip, rcm)
