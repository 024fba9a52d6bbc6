"""The trainer metrics against closed forms: minimum-jerk jerk, a constant roll's tilt, a rest's idle time."""

import numpy as np
import pytest

from telemanip.model.endoscope_camera import EndoscopeCamera
from telemanip.model.task_targets import TaskTarget
from telemanip.tasks.camera_navigation import CameraNavigationTask
from telemanip.tasks.trainer_metrics import Threshold, dimensionless_jerk, horizon_tilt_deg, score_ceiling

#: Hogan & Sternad's dimensionless jerk of one straight minimum-jerk movement: with
#: x = A (10 s^3 - 15 s^4 + 6 s^5), int_0^D x'''^2 dt = 720 A^2 / D^5 and v_peak = 1.875 A / D.
MINIMUM_JERK_DJ = 720.0 / 1.875**2


def minimum_jerk(duration, amplitude, rate=100.0):
    t = np.linspace(0.0, duration, int(round(duration * rate)) + 1)
    s = t / duration
    blend = 10 * s**3 - 15 * s**4 + 6 * s**5
    return t, np.outer(blend, amplitude)


def test_a_straight_minimum_jerk_path_has_the_closed_form_dimensionless_jerk():
    t, p = minimum_jerk(2.0, [0.02, 0.01, 0.0])
    # the 8 Hz low-pass and the jerk's jump at the ends (filtered, sampled at 100 Hz) take 4.0 %
    assert dimensionless_jerk(t, p) == pytest.approx(MINIMUM_JERK_DJ, rel=0.05)
    assert dimensionless_jerk(t, p, cutoff_hz=None) == pytest.approx(MINIMUM_JERK_DJ, rel=0.03)
    # dimensionless: the same shape five times larger and twice as slow gives the same figure
    t2, p2 = minimum_jerk(4.0, [0.10, 0.05, 0.0])
    assert dimensionless_jerk(t2, p2) == pytest.approx(dimensionless_jerk(t, p), rel=0.03)
    # an arrest (the movement in two halves with a 1 s rest between) is less smooth (Hogan & Sternad's point)
    half_t, half_p = minimum_jerk(1.0, [0.01, 0.005, 0.0])
    arrested_t = np.concatenate([half_t, half_t[1:] + 1.0, half_t[1:] + 2.0])
    arrested_p = np.vstack([half_p, np.repeat(half_p[-1:], len(half_t) - 1, 0), half_p[1:] + half_p[-1]])
    assert dimensionless_jerk(arrested_t, arrested_p) > 4.0 * MINIMUM_JERK_DJ


def rolled(angle_deg, position=(0.0, 0.0, 0.10)):
    """A camera looking down the trocar axis, its picture's up direction turned by ``angle_deg`` from cranial (+x)."""
    a = np.radians(angle_deg)
    up = np.array([np.cos(a), np.sin(a), 0.0])
    z = np.array([0.0, 0.0, 1.0])
    y = -up  # OpenCV: y down the picture
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([np.cross(y, z), y, z])
    pose[:3, 3] = position
    return pose


@pytest.mark.parametrize("angle", [0.0, 12.0, -37.0, 90.0, 150.0])
def test_a_constant_roll_gives_its_own_angle_as_horizon_tilt(angle):
    assert horizon_tilt_deg(rolled(angle)) == pytest.approx(abs(angle), abs=1e-9)


TARGET = TaskTarget(1, "bowel", np.array([0.0, 0.0, 0.15]))


def run(poses_at, duration=6.0, rate=100.0):
    task = CameraNavigationTask([TARGET, TaskTarget(2, "liver", np.array([0.05, 0.0, 0.15]))], EndoscopeCamera(0.0))
    for k in range(int(duration * rate) + 1):
        t = k / rate
        task.update(t, poses_at(t), 0.0)
    return task.score()


def test_a_path_resting_5_s_is_idle_at_least_4_5_s_and_a_held_target_is_not_idle():
    # 5 s resting away from the target, then 1 s moving at 20 mm/s (faster than the 1 mm/s idle speed)
    def poses(t):
        return rolled(0.0, (0.03 + 0.02 * max(0.0, t - 5.0), 0.0, 0.10))

    score = run(poses)
    assert score.idle_time_s >= 4.5
    assert score.idle_time_s == pytest.approx(5.0, abs=0.011)  # to the sample
    # resting 20 mm off target 1, then on it, centred at 50 mm from 0.50 s: held (done after 1 s),
    # then resting off target 2: idle before the move (0-0.49 s) and after the hold (1.50-3.50 s), not in it
    held = run(lambda t: rolled(0.0, (0.02 if t < 0.5 else 0.0, 0.0, 0.10)), duration=3.5)
    assert held.completed == 1 and held.target_times_s == pytest.approx([1.5], abs=1e-9)
    assert held.idle_time_s == pytest.approx(0.49 + 2.0, abs=0.011)


def test_optimal_view_fraction_and_tilt_over_a_run():
    # centred on target 1 at 50 mm, rolled 20 deg, for 0.5 s, off it for the next 0.5 s, then 1.5 s on it again
    def poses(t):
        return rolled(20.0, (0.0 if t < 0.5 or t >= 1.0 else 0.02, 0.0, 0.10))

    score = run(poses, duration=2.5)
    # the hold starts at 1.0 s and ends the target at 2.0 s; the task runs to 2.5 s on target 2 (never centred)
    assert score.completed == 1
    # sample and hold at 100 Hz: samples 100-200 were centred, each counting until the next; samples
    # 0-49 were centred too, but before the task's first move (at 0.50 s), where nothing counts
    assert score.optimal_view_fraction == pytest.approx(1.01 / 2.5, abs=1e-9)
    assert score.horizon_tilt_deg_mean == pytest.approx(20.0, abs=1e-9)
    assert score.horizon_tilt_deg_max == pytest.approx(20.0, abs=1e-9)
    assert 0.0 <= score.score <= 100.0
    assert score.passed["horizon_tilt_deg_max"] and not score.passed["completed_fraction"]


def test_a_start_tilted_beyond_the_max_tilts_threshold_caps_the_score_for_every_path():
    # the max tilt is at least the first sample's: 61 deg (the home pose's) gets (90 - 61) / (90 - 30) of its
    # point whatever follows, every other metric at most its full point
    assert score_ceiling(61.0) == pytest.approx(100.0 * (5.0 + 29.0 / 60.0) / 6.0, abs=1e-9)
    assert score_ceiling(30.0) == score_ceiling(0.0) == score_ceiling(float("nan")) == 100.0
    # the task says so: from a start rolled 61 deg, whatever the run does next
    score = run(lambda t: rolled(61.0 if t < 0.5 else 0.0, (0.0 if t < 0.5 else 0.02, 0.0, 0.10)), duration=2.0)
    assert score.start_tilt_deg == pytest.approx(61.0, abs=1e-9) and score.score_ceiling == score_ceiling(61.0)
    assert score.format_ceiling().startswith("best score from this start 91/100: the horizon was tilted 61 deg")
    assert score.to_dict()["score_ceiling"] == score.score_ceiling
    level = run(lambda t: rolled(0.0), duration=1.0)
    assert level.score_ceiling == 100.0 and level.format_ceiling() == ""


def test_a_threshold_gives_full_points_when_passed_and_none_at_its_zero():
    low = Threshold("x", 10.0, False, 40.0)
    assert (low.points(5.0), low.points(10.0), low.points(25.0), low.points(40.0), low.points(99.0)) == (
        1.0,
        1.0,
        0.5,
        0.0,
        0.0,
    )
    high = Threshold("y", 0.5, True, 0.0)
    assert high.passed(0.5) and not high.passed(0.49) and high.points(0.25) == 0.5
    assert not high.passed(float("nan")) and high.points(float("nan")) == 0.0


def servo_rest(t, seed=0):
    """The servo's residual motion of a scope at rest [m].

    The realistic loop's tip at home, measured over 61 s: 1-7 um RMS per axis, 90 % of its power below
    0.5 Hz (a drift; its speed filtered at 8 Hz has a median of 0.005 mm/s) and 9 % at 20-50 Hz (the
    servo's hunting); modelled as seeded sinusoids of those bands and sizes (median 0.005-0.008 mm/s).
    """
    rng = np.random.default_rng(seed)
    drift = sum(
        4e-6 * np.sin(2 * np.pi * rng.uniform(0.01, 0.2) * t[:, None] + rng.uniform(0, 2 * np.pi, 3)) for _ in range(4)
    )
    hunting = sum(
        1.5e-6 * np.sin(2 * np.pi * rng.uniform(20.0, 50.0) * t[:, None] + rng.uniform(0, 2 * np.pi, 3))
        for _ in range(4)
    )
    return drift + hunting


def test_a_scope_left_alone_has_no_dimensionless_jerk_and_rest_around_a_movement_does_not_count():
    # 600 s at rest: filtered at 8 Hz the residual motion never reaches the 1 mm/s movement speed, so
    # there is no movement to measure: its peak speed and its jerk both vanish (0/0), and there is none
    t = np.arange(60001) / 100.0
    assert np.isnan(dimensionless_jerk(t, [0.0, 0.0, 0.10] + servo_rest(t)))
    # the same rest with one minimum-jerk movement in it (20 mm in 1.5 s, as the scripted visits of
    # docs/task.md move): the rest before and after is no part of the movement (Hogan & Sternad's
    # duration is the movement's), so it keeps its closed form: 1.9 % low plain (the 8 Hz filter and
    # the sampled ends), and the rest's drift may move each end of the span by one 10 ms sample
    # (0.67 % of D, 2 % of D^3): 6.4 % low at most over 30 seeds; counted over the whole 600 s record
    # it would be (601.5 / 1.5)^3 = 6.4e7 times larger
    move_t, move_p = minimum_jerk(1.5, [0.016, 0.012, 0.0])
    t = np.concatenate([np.arange(30000) / 100.0, 300.0 + move_t, 301.5 + np.arange(1, 30001) / 100.0])
    p = np.vstack([np.repeat(move_p[:1], 30000, 0), move_p, np.repeat(move_p[-1:], 30000, 0)])
    assert dimensionless_jerk(t, p + [0.0, 0.0, 0.10] + servo_rest(t, seed=1)) == pytest.approx(
        MINIMUM_JERK_DJ, rel=0.07
    )


def test_the_idle_run_is_the_time_idle_without_a_break():
    # resting 3 s, moving 1 s at 20 mm/s, resting 2 s: the run is the last rest's 2 s, the idle time both rests'
    def poses(t):
        return rolled(0.0, (0.03 + 0.02 * min(max(0.0, t - 3.0), 1.0), 0.0, 0.10))

    task = CameraNavigationTask([TARGET, TaskTarget(2, "liver", np.array([0.05, 0.0, 0.15]))], EndoscopeCamera(0.0))
    for k in range(601):
        task.update(k / 100, poses(k / 100), 0.0)
    assert task.metrics.idle_run == pytest.approx(2.0, abs=0.011)  # to the sample
    assert task.metrics.idle_time == pytest.approx(5.0, abs=0.011)
