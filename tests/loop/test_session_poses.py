"""The log's poses of every row: pinocchio's link rotations, quaternions and the trocar geometry within roundings."""

import numpy as np
import pinocchio as pin
import pytest

from telemanip.loop.session_poses import quaternions_xyzw, session_poses
from telemanip.model.rotations import quaternion_xyzw

#: Quaternion entries are sums and quotients of a few entries of a rotation (all within 1): a handful
#: of roundings of 2^-53 each. 16 of them, 1.8e-15, bounds what two orders of summation may differ by.
QUATERNION_TOLERANCE = 16 * 2.0**-53


@pytest.fixture(scope="module")
def configurations(robot):
    """Joint vectors across the joints' ranges and beyond (+-pi), and the home pose."""
    rng = np.random.default_rng(11)
    return np.vstack([rng.uniform(-np.pi, np.pi, (400, robot.nq)), np.zeros((1, robot.nq))])


def test_link_rotations_are_pinocchios(kinematics, configurations):
    model = kinematics.robot.model
    data = model.createData()
    poses = session_poses(kinematics, configurations)
    for k in (0, 17, 399, 400):
        pin.forwardKinematics(model, data, configurations[k])
        for i in range(1, model.njoints):
            np.testing.assert_array_equal(poses.link_rotations[i - 1, k], data.liMi[i].rotation)


def test_quaternions_are_pinocchios_in_every_branch_within_roundings():
    """Random rotations: about a third have a negative trace, which takes each of the three other branches."""
    rng = np.random.default_rng(5)
    rotations = np.array([pin.exp3(rng.normal(size=3) * rng.uniform(0.0, 3.1)) for _ in range(3000)])
    rotations = np.concatenate([rotations, [np.eye(3), np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0])]])
    trace = np.trace(rotations, axis1=1, axis2=2)
    largest = np.argmax(np.diagonal(rotations, axis1=1, axis2=2), axis=1)
    assert {int(i) for i in largest[trace <= 0]} == {0, 1, 2}
    np.testing.assert_allclose(
        quaternions_xyzw(rotations), [quaternion_xyzw(r) for r in rotations], rtol=0, atol=QUATERNION_TOLERANCE
    )


def test_tip_and_rcm_agree_with_trocar_kinematics_within_roundings(kinematics, configurations):
    """The same pinocchio placements, the trocar geometry summed in another order: a few roundings of numbers
    under 1.6 m (the reach from the trocar): 8 roundings of 2^-53 * 1.6 m is 1.4e-15 m, the bound used."""
    poses = session_poses(kinematics, configurations)
    reference = [kinematics.tip_and_rcm(q) for q in configurations]
    bound = 8 * 2.0**-53 * 1.6
    np.testing.assert_allclose(poses.tip, [tip for tip, _ in reference], rtol=0, atol=bound)
    np.testing.assert_allclose(poses.rcm_error, [rcm for _, rcm in reference], rtol=0, atol=bound)
