"""Closed-form PUMA 560 IK against pinocchio's forward kinematics of the URDF the robot loads."""

import itertools

import numpy as np
import pytest

from telemanip.model.puma_ik import Branch, PumaInverseKinematics


@pytest.fixture(scope="module")
def ik(robot):
    return PumaInverseKinematics(robot)


def wrist_pose(robot, q):
    T = robot.frame_pose(q, "wrist")  # DH frame 6, as pinocchio places it from the URDF
    return T[:3, 3], T[:3, :3]


def test_round_trip_over_the_joint_space_keeps_every_branch(robot, ik, rng):
    """5000 uniform joint vectors inside the limits: FK (pinocchio) then IK from themselves gives them back."""
    lower, upper = robot.joint_lower, robot.joint_upper
    worst, branches = 0.0, set()
    for q in rng.uniform(lower, upper, (5000, 6)):
        wrist, rotation = wrist_pose(robot, q)
        solved = ik.solve(wrist, rotation, q)
        worst = max(worst, np.abs(solved - q).max())
        branches.add(ik.branch(q))
    assert worst < 1e-9, worst
    assert len(branches) == 8  # shoulder, elbow and wrist signs all seen


@pytest.mark.parametrize("signs", list(itertools.product((1.0, -1.0), repeat=3)))
def test_each_branch_reaches_the_same_pose_and_stays_on_its_branch(robot, ik, signs):
    """From a seed on any of the eight branches the solution is on that branch and has the pose asked."""
    q = np.array([0.5, 0.9, -3.2, 0.3, -0.86, 0.4])
    wrist, rotation = wrist_pose(robot, q)
    seed = q.copy()
    # a seed on the wanted branch: solve with that branch forced, then use the result as the seed
    arm = ik.arm(wrist, Branch(*signs), seed.tolist())
    assert arm is not None
    seed[:3] = arm
    if np.sign(np.sin(seed[4])) != signs[2]:
        seed[3:] = seed[3] + np.pi, -seed[4], seed[5] + np.pi  # the wrist flip
    solved = ik.solve(wrist, rotation, seed)
    assert ik.branch(solved) == Branch(*signs)
    np.testing.assert_allclose(robot.frame_pose(solved, "wrist"), robot.frame_pose(q, "wrist"), atol=1e-12)


def test_angles_are_the_two_pi_copies_nearest_the_seed(robot, ik):
    q = np.array([0.5, 0.9, -3.2, 0.3, -0.86, 4.0])  # theta3 below -pi, theta6 above pi
    wrist, rotation = wrist_pose(robot, q)
    np.testing.assert_allclose(ik.solve(wrist, rotation, q + 0.1), q, atol=1e-12)
    shifted = q - 2.0 * np.pi * np.array([0, 0, 0, 0, 0, 1])
    np.testing.assert_allclose(ik.solve(wrist, rotation, shifted), shifted, atol=1e-12)


def test_a_wrist_centre_out_of_reach_has_no_solution(robot, ik):
    q = np.array([0.5, 0.9, -3.2, 0.3, -0.86, 0.4])
    wrist, rotation = wrist_pose(robot, q)
    assert ik.solve(wrist * 10.0, rotation, q) is None  # beyond the stretched arm
    assert ik.solve(np.array([0.0, 0.0, 0.9]), rotation, q) is None  # inside the shoulder offset's cylinder
