"""The log's poses of every row at once: pinocchio's placements and quaternions to the bit, the tip within roundings."""

import numpy as np
import pinocchio as pin
import pytest

from telemanip.loop.session_poses import compose, quaternions_xyzw, session_poses
from telemanip.model.rotations import quaternion_xyzw


@pytest.fixture(scope="module")
def configurations(robot):
    """Joint vectors across the joints' ranges and beyond (+-pi), and the home pose."""
    rng = np.random.default_rng(11)
    return np.vstack([rng.uniform(-np.pi, np.pi, (400, robot.nq)), np.zeros((1, robot.nq))])


def test_link_placements_and_their_products_are_pinocchios_bit_for_bit(kinematics, configurations):
    model = kinematics.robot.model
    data = model.createData()
    poses = session_poses(kinematics, configurations)
    for k, q in enumerate(configurations):
        pin.forwardKinematics(model, data, q)
        for i in range(1, model.njoints):
            np.testing.assert_array_equal(poses.link_rotations[i - 1, k], data.liMi[i].rotation)
            np.testing.assert_array_equal(poses.link_translations[i - 1, k], data.liMi[i].translation)
            if i > 1:  # the chain: oMi = oMparent * liMi, as pinocchio multiplies
                parent, link, child = data.oMi[i - 1], data.liMi[i], data.oMi[i]
                rotation, translation = compose(parent.rotation, parent.translation, link.rotation, link.translation)
                np.testing.assert_array_equal(rotation, child.rotation)
                np.testing.assert_array_equal(translation, child.translation)


def test_quaternions_are_pinocchios_bit_for_bit_in_every_branch():
    """Random rotations: about a third have a negative trace, which takes each of Eigen's three other branches."""
    rng = np.random.default_rng(5)
    rotations = np.array([pin.exp3(rng.normal(size=3) * rng.uniform(0.0, 3.1)) for _ in range(3000)])
    rotations = np.concatenate([rotations, [np.eye(3), np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0])]])
    trace = np.trace(rotations, axis1=1, axis2=2)
    largest = np.argmax(np.diagonal(rotations, axis1=1, axis2=2), axis=1)
    assert {int(i) for i in largest[trace <= 0]} == {0, 1, 2}
    np.testing.assert_array_equal(quaternions_xyzw(rotations), [quaternion_xyzw(r) for r in rotations])


def test_tip_and_rcm_agree_with_trocar_kinematics_within_roundings(kinematics, configurations):
    """numpy hands tip_and_rcm's dot products to BLAS (fused multiply-adds); summed plainly here they may
    differ by a few roundings of numbers under 1.6 m (the reach from the trocar): 8 roundings of 2^-53 * 1.6 m
    is 1.4e-15 m, the bound used."""
    poses = session_poses(kinematics, configurations)
    reference = [kinematics.tip_and_rcm(q) for q in configurations]
    bound = 8 * 2.0**-53 * 1.6
    np.testing.assert_allclose(poses.tip, [tip for tip, _ in reference], rtol=0, atol=bound)
    np.testing.assert_allclose(poses.rcm_error, [rcm for _, rcm in reference], rtol=0, atol=bound)
