"""Rotation matrices as quaternions, through pinocchio, without its converter's leak; the 3-vector cross product.

``pin.Quaternion(R)`` (pinocchio 4.1.0, the PyPI wheel) keeps about 80 bytes for every call:
measured, 200 000 calls grew the process by 15.3 MiB, and ``pin.SE3(R, p)`` followed by
``pin.SE3ToXYZQUAT`` by nothing. The viewer turns 7 link rotations into quaternions 36 times a
second, which alone grew the server by about 1.2 MiB a minute; a one-hour session log writes
2.5 million. Every quaternion of the project goes through here.
"""

import numpy as np
import pinocchio as pin

_ORIGIN = np.zeros(3)


def quaternion_xyzw(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a 3x3 rotation matrix (pinocchio's, ``w >= 0`` not enforced)."""
    return pin.SE3ToXYZQUAT(pin.SE3(np.asarray(rotation, float), _ORIGIN))[3:]


def quaternion_wxyz(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a 3x3 rotation matrix (viser's order)."""
    return quaternion_xyzw(rotation)[[3, 0, 1, 2]]


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors (``np.cross`` costs about 10x more at this size: it moves axes)."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])
