"""Trocar kinematics: exact RCM, consistent rates, feasible default scene, clamping of bad targets."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from telemanip.errors import ConfigurationError, UnreachableTargetError
from telemanip.model.trocar import Trocar, TrocarLimits, default_trocar
from telemanip.model.trocar_kinematics import TrocarKinematics
from telemanip.sim.trajectory import CircleTrajectory


def random_targets(rng, n, radius=0.03, centre=(0.0, 0.0, 0.10)):
    directions = rng.normal(size=(n, 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    return np.asarray(centre) + radius * rng.uniform(0.0, 1.0, (n, 1)) ** (1 / 3) * directions


class BreathingCircle:
    """The paper's circle with the depth breathing 10 mm at 0.7 Hz: the tip also moves along the shaft.

    (On the plain circle |p| is constant, so v . z = 0 and the 2 v x z' term of h'' vanishes.)
    """

    def __init__(self) -> None:
        self.circle = CircleTrajectory(radius=0.02, period=4.0, depth=0.10, ramp_time=1.0)
        self.amplitude, self.omega = 0.01, 2.0 * np.pi * 0.7

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        p, v, a = self.circle.sample(t)
        A, w = self.amplitude, self.omega
        along = np.array([0.0, 0.0, 1.0])
        return p + A * np.sin(w * t) * along, v + A * w * np.cos(w * t) * along, a - A * w**2 * np.sin(w * t) * along


def central_difference_bounds(QDD: np.ndarray, dt: float) -> tuple[float, float]:
    """Largest third and fourth joint derivatives [rad/s^3, rad/s^4], by central differences of qdd."""
    jerk = (QDD[2:] - QDD[:-2]) / (2 * dt)
    return float(np.abs(jerk).max()), float(np.abs(jerk[2:] - jerk[:-2]).max() / (2 * dt))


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
    """The minimum-norm rates against central differences of the Newton solve they belong to."""
    home = kinematics.home()
    for target in random_targets(rng, 5):
        q = kinematics.solve_report_newton(target, home).q
        direction = rng.normal(size=3)
        h = 1e-6
        q_plus = kinematics.solve_report_newton(target + h * direction, q).q
        q_minus = kinematics.solve_report_newton(target - h * direction, q).q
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
    # a central difference errs by dt^2/6 |x'''|: here |q'''| <= 4.8 rad/s^3 and |q''''| <= 28.2 rad/s^4
    # (from the samples' own qdd; the largest at the end of the 1-s ramp), so by 8.0e-7 rad/s and
    # 4.7e-6 rad/s^2; Newton's 1e-12 rounding adds 1e-12 / dt = 1e-9
    third = np.abs(QDD[2:] - QDD[:-2]).max() / (2 * dt)
    jerk = (QDD[2:] - QDD[:-2]) / (2 * dt)
    fourth = np.abs(jerk[2:] - jerk[:-2]).max() / (2 * dt)
    assert third < 4.8 and fourth < 28.2
    np.testing.assert_allclose(QD[1:-1], fd_velocity, atol=1.1 * dt**2 / 6 * 4.8 + 1e-9)
    np.testing.assert_allclose(QDD[1:-1], fd_acceleration, atol=1.1 * dt**2 / 6 * 28.2 + 1e-9)
    # continuity: no IK branch jump or roll flip between two 1 ms samples
    assert np.abs(np.diff(Q, axis=0)).max() < 1e-3
    assert max(kinematics.rcm_error(s.q) for s in samples[::50]) < 1e-9


def test_reference_rates_are_consistent_along_the_breathing_circle(kinematics):
    """The same check with the tip moving along the shaft too; the bound is dt^2/6 times the next derivative."""
    trajectory = BreathingCircle()
    dt = 1e-3
    q = kinematics.home()
    samples = []
    for k in range(1600):
        reference = kinematics.reference(q, *trajectory.sample(k * dt))
        samples.append(reference)
        q = reference.q
    Q, QD, QDD = (np.array([getattr(s, name) for s in samples]) for name in ("q", "qd", "qdd"))
    third, fourth = central_difference_bounds(QDD, dt)
    np.testing.assert_allclose(QD[1:-1], (Q[2:] - Q[:-2]) / (2 * dt), atol=1.5 * dt**2 / 6 * third + 1e-9)
    np.testing.assert_allclose(QDD[1:-1], (QD[2:] - QD[:-2]) / (2 * dt), atol=1.5 * dt**2 / 6 * fourth + 1e-9)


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


# ---- the closed form against Newton --------------------------------------------------------


def transported_x(seed_rotation, shaft):
    """The seed's x axis turned by the smallest rotation taking its shaft onto ``shaft`` (scipy, axis-angle)."""
    z_seed = seed_rotation[:, 2]
    axis = np.cross(z_seed, shaft)
    angle = np.arctan2(np.linalg.norm(axis), z_seed @ shaft)
    rotvec = axis / np.linalg.norm(axis) * angle if angle > 0.0 else np.zeros(3)
    return Rotation.from_rotvec(rotvec).apply(seed_rotation[:, 0])


def newton_with_roll(kinematics, target_world, seed, x_goal, iterations=60):
    """Today's Newton rows plus the roll row of roll_about_shaft: the closed form's roll, found by iteration."""
    q = np.array(seed, float)
    for _ in range(iterations):
        tip, R, J = kinematics._kinematics(q)
        residual = np.empty(6)
        residual[:5] = kinematics._residual(tip, R, target_world)
        residual[5] = np.arctan2(np.cross(R[:, 0], x_goal) @ R[:, 2], R[:, 0] @ x_goal)
        if np.abs(residual).max() < 1e-13:
            return q
        A = np.empty((6, 6))
        A[:5] = kinematics._constraint_jacobian(tip, R, J)
        A[5] = R[:, 2] @ J[3:]
        step = np.linalg.solve(A, np.concatenate([-residual[:5], [residual[5]]]))
        q += step * min(1.0, 0.2 / np.abs(step).max())
    raise AssertionError("Newton with the roll row did not converge")


def random_case(robot, rng, kind):
    """A joint vector, a trocar through its shaft and a seed near it on the same branch.

    ``kind``: "free" (anywhere inside the margins), "wrist" (|theta5| within 1.5 deg above the
    5-deg margin) or "limits" (one joint within 1.5 deg inside its 2-deg margin).
    """
    margin = np.radians(2.0)
    lower, upper = robot.joint_lower + margin, robot.joint_upper - margin
    while True:
        q = rng.uniform(lower + 0.1, upper - 0.1)
        if kind == "wrist":
            q[4] = rng.choice((-1.0, 1.0)) * np.radians(rng.uniform(5.05, 6.5))
        elif kind == "limits":
            j = rng.integers(6)
            inside = np.radians(rng.uniform(0.05, 1.5))
            q[j] = lower[j] + inside if rng.random() < 0.5 else upper[j] - inside
        if abs(np.sin(q[4])) > np.sin(np.radians(5.0)):
            break
    T = robot.frame_pose(q, "tip")
    depth = rng.uniform(0.05, 0.2)
    pose = np.eye(4)  # trocar frame: z tilted up to 30 deg from the shaft, origin on the shaft
    tilt = Rotation.from_rotvec(
        np.radians(rng.uniform(0.0, 30.0)) * np.array([np.cos(a := rng.uniform(0, 6.3)), np.sin(a), 0.0])
    )
    pose[:3, :3] = T[:3, :3] @ tilt.as_matrix()
    pose[:3, 3] = T[:3, 3] - depth * T[:3, 2]
    seed = q + rng.normal(0.0, 0.003, 6)
    return q, Trocar(pose=pose), seed


@pytest.mark.parametrize(("kind", "count"), [("free", 1500), ("wrist", 750), ("limits", 750)])
def test_closed_form_agrees_with_newton_on_the_same_branch(robot, rng, kind, count):
    """3000 seeded reachable targets (free, at the wrist margin, at the joint limits).

    * the closed form puts the tip on the target and the shaft through the trocar to 1e-9 m;
    * Newton with the closed form's roll (the seed's x axis carried without spin, from scipy's
      axis-angle) lands on the same joints to 1e-9 rad, so the branch and the 2 pi copies agree;
    * today's minimum-norm Newton lands on a joint vector the closed form reproduces from its
      pose to 1e-9 rad, from the same seed (the same branch and copies).
    """
    worst_m = worst_rad = worst_pose_rad = 0.0
    checked = failures = crossed = 0
    branches = set()
    for _ in range(count):
        q_true, trocar, seed = random_case(robot, rng, kind)
        kinematics = TrocarKinematics(robot, trocar)
        target = trocar.to_trocar(robot.frame_pose(q_true, "tip")[:3, 3])
        q, failure, _ = kinematics._closed_form(target, seed)  # the attempt solve_report makes first
        newton_q, converged, _ = kinematics._newton(trocar.to_world(target), seed)
        assert converged
        # today's Newton: its own pose, solved in closed form from the seed, gives its joints back
        T_newton = robot.frame_pose(newton_q, "wrist")
        if kinematics._ik.branch(newton_q) == kinematics._ik.branch(seed):
            pose_q = kinematics._ik.solve(T_newton[:3, 3], T_newton[:3, :3], seed)
            worst_pose_rad = max(worst_pose_rad, np.abs(pose_q - newton_q).max())
        else:
            crossed += 1  # today's Newton crossed the stretched elbow
        if failure is not None:  # the seed's roll carried over leaves a joint limit: Newton's must agree
            failures += 1
            x_goal = transported_x(
                robot.frame_pose(seed, "tip")[:3, :3],
                (trocar.to_world(target) - trocar.origin) / np.linalg.norm(target),
            )
            reference = newton_with_roll(kinematics, trocar.to_world(target), seed, x_goal)
            assert kinematics._feasible(reference) is not None
            continue
        checked += 1
        solution = kinematics.solve_report(target, seed)
        assert solution.limits_acted == ()
        np.testing.assert_allclose(solution.q, q, atol=1e-12)  # the same, from the clamp's rounded target
        tip, rcm = kinematics.tip_and_rcm(q)
        worst_m = max(worst_m, np.abs(tip - target).max(), rcm)
        x_goal = transported_x(
            robot.frame_pose(seed, "tip")[:3, :3], (trocar.to_world(target) - trocar.origin) / np.linalg.norm(target)
        )
        reference = newton_with_roll(kinematics, trocar.to_world(target), seed, x_goal)
        if kinematics._ik.branch(reference) != kinematics._ik.branch(seed):
            crossed += 1  # Newton's path crossed a singularity (the stretched elbow): not the seed's branch
            continue
        worst_rad = max(worst_rad, np.abs(reference - q).max())
        assert kinematics._ik.branch(q) == kinematics._ik.branch(seed)
        branches.add(kinematics._ik.branch(q))
    print(
        f"{kind}: {checked} solved on {len(branches)} branches, {failures} refused, {crossed} Newton off the "
        f"branch; max {worst_m:.1e} m, {worst_rad:.1e} rad, pose {worst_pose_rad:.1e} rad"
    )
    assert checked > 0.6 * count and crossed < 0.02 * count and len(branches) == 8
    assert worst_m < 1e-9 and worst_rad < 1e-9 and worst_pose_rad < 1e-9


def test_trocar_rates_are_the_derivatives_of_the_closed_form(kinematics, rng):
    """qd against central differences of the closed-form solve (h = 1e-6 m: error ~1e-12 h^-1 + h^2)."""
    home = kinematics.home()
    for target in random_targets(rng, 5):
        q = kinematics.solve(target, home)
        direction = rng.normal(size=3)
        h = 1e-6
        q_plus = kinematics.solve(target + h * direction, q)
        q_minus = kinematics.solve(target - h * direction, q)
        qd, _ = kinematics.trocar_rates(q, direction, np.zeros(3))
        np.testing.assert_allclose(qd, (q_plus - q_minus) / (2 * h), atol=1e-5)


def test_trocar_rates_follow_a_rolling_circle_to_the_central_difference_bound(kinematics):
    """Along the breathing circle solved in closed form, with a roll ramp: qd and qdd match central differences.

    A central difference errs by dt^2/6 |x'''|; the bound uses x''' estimated from the samples
    themselves (one more difference), times 1.5, plus the solver's rounding over 2 dt.
    """
    trajectory = BreathingCircle()
    dt = 1e-3
    q = kinematics.home()
    Q, QD, QDD = [], [], []
    for k in range(1200):
        p, v, a = trajectory.sample(k * dt)
        t = k * dt
        roll, roll_rate, roll_acceleration = 0.1 * t**2, 0.2 * t, 0.2  # a roll that speeds up
        q = kinematics.solve(p, q)
        if k:
            q, refused = kinematics.roll_about_shaft(q, roll - 0.1 * (t - dt) ** 2)
            assert refused is None
        qd, qdd = kinematics.trocar_rates(q, v, a, roll_rate, roll_acceleration)
        Q.append(q), QD.append(qd), QDD.append(qdd)
    Q, QD, QDD = np.array(Q), np.array(QD), np.array(QDD)
    fd_velocity = (Q[2:] - Q[:-2]) / (2 * dt)
    fd_acceleration = (QD[2:] - QD[:-2]) / (2 * dt)
    third, fourth = central_difference_bounds(QDD, dt)
    rounding = 2e-12 / dt
    np.testing.assert_allclose(QD[1:-1], fd_velocity, atol=1.5 * dt**2 / 6 * third + rounding)
    np.testing.assert_allclose(QDD[1:-1], fd_acceleration, atol=1.5 * dt**2 / 6 * fourth + rounding)


def test_the_live_roll_keeps_tip_and_shaft_and_turns_the_tool_x_axis(robot, kinematics):
    q = kinematics.home()
    turned, refused = kinematics.roll_about_shaft(q, 0.4)
    assert refused is None
    before, after = robot.frame_pose(q, "tip"), robot.frame_pose(turned, "tip")
    np.testing.assert_allclose(after[:3, 3], before[:3, 3], atol=1e-12)
    np.testing.assert_allclose(after[:3, 2], before[:3, 2], atol=1e-12)
    expected = Rotation.from_rotvec(0.4 * before[:3, 2]).apply(before[:3, 0])
    np.testing.assert_allclose(after[:3, 0], expected, atol=1e-12)
    # the spin direction is the 6x6 trocar Jacobian's last column: a roll rate of 1 gives it
    qd, _ = kinematics.trocar_rates(q, np.zeros(3), np.zeros(3), 1.0, 0.0)
    np.testing.assert_allclose(qd, kinematics.spin_direction(q), atol=1e-12)


# ---- failure branches (issue 25) -----------------------------------------------------------


@pytest.mark.parametrize(
    ("limits", "message"),
    [
        ({"min_depth": 0.0}, "0 < min_depth < max_depth"),
        ({"min_depth": 0.3, "max_depth": 0.2}, "0 < min_depth < max_depth"),
        ({"cone_half_angle_deg": 0.0}, "cone_half_angle_deg"),
        ({"cone_half_angle_deg": 90.0}, "cone_half_angle_deg"),
    ],
)
def test_trocar_limits_refuse_bad_values(limits, message):
    with pytest.raises(ConfigurationError, match=message):
        TrocarLimits(**limits)
    TrocarLimits(min_depth=0.01, max_depth=0.02, cone_half_angle_deg=89.0)  # the edges inside are fine


@pytest.mark.parametrize("solver", ["solve_report", "solve_report_newton"])
def test_the_wrist_margin_alone_stops_a_target(robot, kinematics, solver):
    """A 25-deg wrist margin: home (|theta5| 49.4 deg) is fine; 20 deg off axis at azimuth 330 deg the wrist
    comes to 17.7 deg. Only the singular check acts (the joints stay inside their limits), and the
    target falls back along the motion to where |theta5| is 25 deg.
    """
    trocar = replace(default_trocar(), limits=TrocarLimits(wrist_margin_deg=25.0))
    strict = TrocarKinematics(robot, trocar)
    home = kinematics.home()
    assert abs(np.degrees(home[4])) > 45.0
    tilt, azimuth = np.radians(20.0), np.radians(330.0)
    target = 0.1 * np.array([np.sin(tilt) * np.cos(azimuth), np.sin(tilt) * np.sin(azimuth), np.cos(tilt)])
    loose = getattr(kinematics, solver)(target, home)
    assert loose.limits_acted == () and abs(np.degrees(loose.q[4])) < 18.0
    solution = getattr(strict, solver)(target, home)
    assert solution.limits_acted == ("singular",)
    assert abs(np.degrees(solution.q[4])) == pytest.approx(25.0, abs=0.01)
    assert solution.rcm_error < 1e-9 and solution.tip_error < 1e-9


@pytest.mark.parametrize("solver", ["solve_report", "solve_report_newton"])
def test_no_fallback_from_a_seed_off_the_trocar(kinematics, solver):
    """An infeasible target and a seed whose shaft misses the trocar (5 mm): nothing to fall back to."""
    seed = kinematics.home().copy()
    seed[0] += 0.01
    assert kinematics.rcm_error(seed) > 1e-3
    far = np.array([0.15, 0.0, 0.16])  # beyond the joints (see the fallback test)
    with pytest.raises(UnreachableTargetError, match="not a feasible point to fall back to"):
        getattr(kinematics, solver)(far, seed)
    # a feasible target from the same seed is solved (the seed only seeds)
    assert getattr(kinematics, solver)(np.array([0.0, 0.0, 0.1]), seed).limits_acted == ()


def test_newton_that_does_not_converge_reports_workspace(robot):
    """One Newton iteration cannot reach a 20 mm step: "workspace", and the fallback finds the last point it can."""
    kinematics = TrocarKinematics(robot, default_trocar(), max_iterations=1)
    home = TrocarKinematics(robot, default_trocar()).home()
    q, converged, iterations = kinematics._newton(kinematics.trocar.to_world(np.array([0.02, 0.0, 0.1])), home)
    assert not converged and iterations == 1
    solution = kinematics.solve_report_newton(np.array([0.02, 0.0, 0.1]), home)
    assert "workspace" in solution.limits_acted
    assert solution.tip_error < 1e-9 and solution.rcm_error < 1e-9  # at the point it did reach
    assert 0.0 < solution.target[0] < 0.02


def test_newton_on_a_singular_system_reports_workspace(kinematics, monkeypatch):
    """np.linalg.solve raising LinAlgError (an exactly singular A A^T) ends Newton unconverged."""
    home = kinematics.home()

    def singular(*args, **kwargs):
        raise np.linalg.LinAlgError("Singular matrix")

    monkeypatch.setattr(np.linalg, "solve", singular)
    q, converged, iterations = kinematics._newton(kinematics.trocar.to_world(np.array([0.01, 0.0, 0.1])), home)
    assert not converged and iterations == 0
    np.testing.assert_array_equal(q, home)  # no step taken
    assert kinematics._attempt(np.array([0.01, 0.0, 0.1]), home)[1] == "workspace"


def test_cone_and_depth_clamp_together(kinematics):
    """A target 60 deg off axis and 400 mm deep comes back on the 50-deg cone at 250 mm, both named."""
    angle = np.radians(60.0)
    request = 0.40 * np.array([np.sin(angle), 0.0, np.cos(angle)])
    clamped, acted = kinematics.trocar.clamp(request)
    assert acted == ("cone", "max_depth")
    assert np.linalg.norm(clamped) == pytest.approx(0.25, rel=1e-12)
    assert np.degrees(np.arccos(clamped[2] / np.linalg.norm(clamped))) == pytest.approx(50.0, abs=1e-9)
    assert clamped[1] == 0.0 and clamped[0] > 0.0  # same azimuth
    shallow, acted = kinematics.trocar.clamp(0.01 * np.array([np.sin(angle), 0.0, np.cos(angle)]))
    assert acted == ("cone", "min_depth") and np.linalg.norm(shallow) == pytest.approx(0.03, rel=1e-12)


def test_the_roll_refuses_workspace_when_the_wrist_has_no_solution(kinematics, monkeypatch):
    """The closed-form roll finds no joints (the IK returns None): q comes back unchanged with "workspace"."""
    q = kinematics.home()
    monkeypatch.setattr(kinematics._ik, "solve", lambda *args: None)
    q_new, refused = kinematics.roll_about_shaft(q, 0.2)
    assert refused == "workspace"
    np.testing.assert_array_equal(q_new, q)


def test_the_apis_pose_and_twist_of_the_tip_agree_with_the_frame_pose_and_finite_differences():
    """tip_pose_xyzquat and tip_frame (the API's streams) against Robot.frame_pose and a central difference."""
    from telemanip.crtk.messages import rotation_of
    from telemanip.model.robot import puma560
    from telemanip.model.trocar import default_trocar
    from telemanip.model.trocar_kinematics import TrocarKinematics

    robot, trocar = puma560(), default_trocar()
    kinematics = TrocarKinematics(robot, trocar)
    data = robot.model.createData()
    rng = np.random.default_rng(11)
    q = kinematics.home()
    for _ in range(4):
        q = q + rng.uniform(-0.1, 0.1, 6)
        qd = rng.uniform(-0.5, 0.5, 6)
        pose_base = robot.frame_pose(q, "tip")
        expected_position = trocar.to_trocar(pose_base[:3, 3])
        expected_rotation = trocar.pose[:3, :3].T @ pose_base[:3, :3]
        xyzquat = kinematics.tip_pose_xyzquat(q, data)
        assert np.allclose(xyzquat[:3], expected_position, atol=1e-12)
        assert np.allclose(rotation_of(xyzquat[3:]), expected_rotation, atol=1e-12)
        position, rotation, linear, angular = kinematics.tip_frame(q, qd, data=data)
        assert np.allclose(position, expected_position, atol=1e-12) and np.allclose(rotation, expected_rotation)
        h = 1e-6
        forward, _, _, _ = kinematics.tip_frame(q + h * qd, data=data)
        backward, _, _, _ = kinematics.tip_frame(q - h * qd, data=data)
        assert np.allclose(linear, (forward - backward) / (2 * h), atol=1e-8)  # central difference: O(h^2)
        _, r_plus, _, _ = kinematics.tip_frame(q + h * qd, data=data)
        _, r_minus, _, _ = kinematics.tip_frame(q - h * qd, data=data)
        skew = (r_plus - r_minus) / (2 * h) @ rotation.T  # dR/dt R^T = [w]x
        assert np.allclose(angular, [skew[2, 1], skew[0, 2], skew[1, 0]], atol=1e-7)
