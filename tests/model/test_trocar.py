"""Trocar kinematics: exact RCM, consistent rates, feasible default scene, clamping of bad targets."""

import numpy as np
import pytest

from telemanip.errors import ConfigurationError, UnreachableTargetError
from telemanip.model.trocar import TrocarKinematics, default_trocar
from telemanip.sim.trajectory import CircleTrajectory


def random_targets(rng, n, radius=0.03, centre=(0.0, 0.0, 0.10)):
    directions = rng.normal(size=(n, 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    return np.asarray(centre) + radius * rng.uniform(0.0, 1.0, (n, 1)) ** (1 / 3) * directions


def test_home_is_on_axis_with_exact_rcm(kinematics):
    q = kinematics.home()
    np.testing.assert_allclose(kinematics.tip_position(q), [0.0, 0.0, 0.10], atol=1e-12)
    assert kinematics.rcm_error(q) < 1e-12


def test_random_reachable_targets_meet_rcm_below_1e9(kinematics, rng):
    home = kinematics.home()
    for target in random_targets(rng, 40):
        solution = kinematics.solve_report(target, home)
        assert solution.limits_acted == ()
        assert solution.rcm_error < 1e-9
        assert solution.tip_error < 1e-9
        assert kinematics.rcm_error(solution.q) < 1e-9  # recomputed, not trusted


def test_rcm_error_is_distance_from_trocar_to_shaft_line(robot, kinematics):
    q = kinematics.home().copy()
    q[0] += 0.01  # turn the base: the shaft line moves sideways
    T = robot.frame_pose(q, "tip")
    c = kinematics.trocar.origin
    p, z = T[:3, 3], T[:3, 2]
    # closed form: |(c - p) - ((c - p).z) z|
    expected = np.linalg.norm((c - p) - ((c - p) @ z) * z)
    assert kinematics.rcm_error(q) == pytest.approx(expected, rel=1e-12)
    assert expected > 1e-3


def test_solution_jacobian_matches_finite_differences(kinematics, rng):
    home = kinematics.home()
    for target in random_targets(rng, 5):
        q = kinematics.solve(target, home)
        direction = rng.normal(size=3)
        h = 1e-6
        q_plus = kinematics.solve(target + h * direction, q)
        q_minus = kinematics.solve(target - h * direction, q)
        finite_difference = (q_plus - q_minus) / (2 * h)
        np.testing.assert_allclose(kinematics.joint_rates(q, direction), finite_difference, atol=1e-5)


def test_reference_rates_are_consistent_along_the_circle(kinematics):
    circle = CircleTrajectory(radius=0.02, period=4.0, depth=0.10, ramp_time=1.0)
    dt = 1e-3
    q = kinematics.home()
    samples = []
    for k in range(1600):
        p, v, a = circle.sample(k * dt)
        reference = kinematics.reference(q, p, v, a)
        samples.append(reference)
        q = reference.q
    Q = np.array([s.q for s in samples])
    QD = np.array([s.qd for s in samples])
    QDD = np.array([s.qdd for s in samples])
    fd_velocity = (Q[2:] - Q[:-2]) / (2 * dt)
    fd_acceleration = (QD[2:] - QD[:-2]) / (2 * dt)
    # central differences are O(dt^2): with |q'''| below ~1 rad/s^3 the error stays below 1e-6
    np.testing.assert_allclose(QD[1:-1], fd_velocity, atol=2e-5)
    np.testing.assert_allclose(QDD[1:-1], fd_acceleration, atol=2e-4)
    # continuity: no IK branch jump or roll flip between two 1 ms samples
    assert np.abs(np.diff(Q, axis=0)).max() < 1e-3
    assert max(kinematics.rcm_error(s.q) for s in samples[::50]) < 1e-9


def test_default_scene_keeps_the_working_sphere_comfortable(robot, kinematics, rng):
    """A 60 mm (diameter) sphere around 100 mm insertion, >= 20 deg from limits and from theta5 = 0."""
    home = kinematics.home()
    lower, upper = robot.joint_lower, robot.joint_upper
    directions = rng.normal(size=(80, 3))
    surface = 0.03 * directions / np.linalg.norm(directions, axis=1)[:, None] + [0.0, 0.0, 0.10]
    for target in np.vstack([surface, random_targets(rng, 20)]):
        solution = kinematics.solve_report(target, home)
        assert solution.limits_acted == ()
        q = solution.q
        assert np.degrees(np.minimum(q - lower, upper - q).min()) > 20.0
        assert np.degrees(abs(q[4])) > 20.0


@pytest.mark.parametrize(
    ("target", "limit"),
    [
        ((0.0, 0.0, 0.01), "min_depth"),
        ((0.0, 0.0, 0.40), "max_depth"),
        ((0.2, 0.0, 0.05), "cone"),
    ],
)
def test_unreachable_targets_are_clamped_and_reported(kinematics, target, limit):
    solution = kinematics.solve_report(np.array(target), kinematics.home())
    assert limit in solution.limits_acted
    assert solution.rcm_error < 1e-9  # still through the trocar
    assert solution.tip_error < 1e-9  # at the feasible target it reports
    assert not np.allclose(solution.target, target)


def test_joint_limited_target_falls_back_along_the_motion(kinematics):
    home = kinematics.home()
    far = np.array([0.15, 0.0, 0.16])  # inside depth (219 mm) and cone (43 deg), beyond the joints
    assert kinematics.trocar.clamp(far)[1] == ()
    solution = kinematics.solve_report(far, home)
    assert set(solution.limits_acted) & {"joint_limit", "singular", "workspace"}
    start = kinematics.tip_position(home)
    # the used target lies on the segment from the seed's tip towards the request
    along = solution.target - start
    towards = far - start
    assert np.linalg.norm(np.cross(along, towards)) < 1e-9 * np.linalg.norm(towards) + 1e-6
    assert 0.0 < along @ towards < towards @ towards
    assert solution.rcm_error < 1e-9
    with pytest.raises(UnreachableTargetError, match="not reachable"):
        kinematics.check_reachable(far, home)


def test_bad_target_values_are_refused(kinematics):
    with pytest.raises(ConfigurationError, match="nan"):
        kinematics.solve(np.array([np.nan, 0.0, 0.1]), kinematics.home())
    with pytest.raises(ConfigurationError, match="q_seed"):
        kinematics.solve(np.array([0.0, 0.0, 0.1]), np.zeros(5))


def test_bare_arm_is_refused(arm):
    with pytest.raises(ConfigurationError, match="endoscope"):
        TrocarKinematics(arm, default_trocar())
