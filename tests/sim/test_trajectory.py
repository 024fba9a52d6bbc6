"""Tip trajectories: closed forms, smoothness by finite differences, CSV input validation."""

import numpy as np
import pytest

from telemanip.errors import ConfigurationError
from telemanip.sim.trajectory import CircleTrajectory, MinimumJerkTrajectory, PathTrajectory


def assert_derivatives_consistent(trajectory, times, h=1e-6, atol_v=1e-7, atol_a=1e-5):
    for t in times:
        p, v, a = trajectory.sample(t)
        p1, v1, _ = trajectory.sample(t + h)
        p0, v0, _ = trajectory.sample(t - h)
        np.testing.assert_allclose((p1 - p0) / (2 * h), v, atol=atol_v)
        np.testing.assert_allclose((v1 - v0) / (2 * h), a, atol=atol_a)


def test_circle_closed_form_after_ramp():
    circle = CircleTrajectory(radius=0.02, period=4.0, depth=0.1, ramp_time=1.0)
    for t in (1.0, 2.3, 7.9):
        p, v, a = circle.sample(t)
        assert np.hypot(p[0], p[1]) == pytest.approx(0.02, rel=1e-12)
        assert p[2] == pytest.approx(0.1)
        assert np.linalg.norm(v) == pytest.approx(0.02 * 2 * np.pi / 4.0, rel=1e-12)  # R omega
        assert np.linalg.norm(a) == pytest.approx(0.02 * (2 * np.pi / 4.0) ** 2, rel=1e-12)  # R omega^2
    # angle after the ramp: omega (t - T/2)
    p, _, _ = circle.sample(3.0)
    assert np.arctan2(p[1], p[0]) == pytest.approx(2 * np.pi / 4.0 * 2.5 - 2 * np.pi, abs=1e-12)


def test_circle_starts_at_rest_and_is_c2():
    circle = CircleTrajectory(radius=0.02, period=4.0, depth=0.1, ramp_time=1.0)
    p, v, a = circle.sample(0.0)
    np.testing.assert_allclose(p, [0.02, 0.0, 0.1])
    assert np.all(v == 0.0) and np.all(a == 0.0)
    assert_derivatives_consistent(circle, [1e-3, 0.3, 0.999, 1.0, 1.001, 2.0, 5.5])
    # acceleration continuous across the end of the ramp
    _, _, a_before = circle.sample(1.0 - 1e-9)
    _, _, a_after = circle.sample(1.0 + 1e-9)
    np.testing.assert_allclose(a_before, a_after, atol=1e-6)


@pytest.mark.parametrize("kwargs", [{"radius": -0.01}, {"period": 0.0}, {"depth": float("nan")}, {"ramp_time": -1}])
def test_circle_bad_values(kwargs):
    with pytest.raises(ConfigurationError, match=str(list(kwargs.values())[0])):
        CircleTrajectory(**kwargs)


def test_minimum_jerk_endpoints_and_midpoint():
    move = MinimumJerkTrajectory(np.zeros(3), np.array([0.01, -0.02, 0.03]), move_time=2.0, start_time=0.5)
    for t, s in ((0.0, 0.0), (0.5, 0.0), (1.5, 0.5), (2.5, 1.0), (9.0, 1.0)):
        np.testing.assert_allclose(move.sample(t)[0], s * move.goal, atol=1e-15)
    for t in (0.5, 2.5):
        assert np.abs(move.sample(t)[1]).max() < 1e-15 and np.abs(move.sample(t)[2]).max() < 1e-15
    # peak speed of minimum jerk: 15/8 * distance / T at mid-time
    assert np.linalg.norm(move.sample(1.5)[1]) == pytest.approx(15 / 8 * np.linalg.norm(move.goal) / 2.0)
    assert_derivatives_consistent(move, [0.7, 1.2, 2.2])


def test_path_spline_interpolates_and_is_c2(tmp_path):
    t = np.linspace(0.0, 3.0, 13)
    points = np.column_stack([0.01 * np.sin(t), 0.01 * np.cos(2 * t), 0.1 + 0.005 * t])
    csv = tmp_path / "path.csv"
    csv.write_text("t,x,y,z\n" + "\n".join(",".join(f"{v:.17g}" for v in row) for row in np.column_stack([t, points])))
    path = PathTrajectory.from_csv(csv)
    for ti, pi in zip(t, points, strict=True):
        np.testing.assert_allclose(path.sample(ti)[0], pi, atol=1e-15)
    np.testing.assert_allclose(path.sample(0.0)[1], 0.0)
    np.testing.assert_allclose(path.sample(3.0)[1], 0.0)
    assert_derivatives_consistent(path, [0.1, 0.9, 1.25, 2.71])
    # second derivative continuous at a knot
    _, _, before = path.sample(t[5] - 1e-9)
    _, _, after = path.sample(t[5] + 1e-9)
    np.testing.assert_allclose(before, after, atol=1e-6)
    assert path.duration == pytest.approx(3.0)


def test_a_path_may_carry_the_scopes_roll_relative_to_its_first_sample(tmp_path):
    t = np.linspace(0.0, 2.0, 9)
    roll = 0.3 + 0.5 * np.sin(t)  # [rad], an offset at the start
    rows = np.column_stack([t, np.zeros_like(t), np.zeros_like(t), np.full_like(t, 0.1), roll])
    csv = tmp_path / "rolled.csv"
    csv.write_text("t,x,y,z,roll\n" + "\n".join(",".join(f"{v:.17g}" for v in row) for row in rows))
    path = PathTrajectory.from_csv(csv)
    # the spline passes through each sample, relative to the first: the master handle's turn since the start
    for ti, ri in zip(t, roll, strict=True):
        assert path.roll_at(ti) == pytest.approx(ri - roll[0], abs=1e-12)
    assert path.roll_at(-1.0) == 0.0 and path.roll_at(5.0) == pytest.approx(roll[-1] - roll[0], abs=1e-12)
    np.testing.assert_allclose(path.sample(1.0)[0], [0.0, 0.0, 0.1], atol=1e-15)  # the tip is read as before
    plain = PathTrajectory.from_text("t,x,y,z\n0,0,0,0.1\n1,0,0,0.1\n")
    assert plain.rolls is None and plain.roll_at(0.5) == 0.0


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("t,x,y,z\n0,0,0,0.1\n1,nan,0,0.1\n", "NaN"),
        ("t,x,y,z\n0,0,0,0.1\n1,0,0\n", "expected 4 values"),
        ("time,x,y,z\n0,0,0,0.1\n1,0,0,0.1\n", "header"),
        ("t,x,y,z\n0,0,0,0.1\n0,0,0,0.1\n", "increase"),
        ("t,x,y,z\n0,0,0,0.1\n1,a,0,0.1\n", "not numeric"),
        ("", "empty"),
        ("t,x,y,z\n0,0,0,0.1\n", "at least 2"),
        ("t,x,y,z,roll\n0,0,0,0.1,0\n1,0,0,0.1\n", "expected 5 values"),
        ("t,x,y,z,roll\n0,0,0,0.1,0\n1,0,0,0.1,inf\n", "NaN or inf"),
    ],
)
def test_path_csv_errors_name_the_problem(tmp_path, content, message):
    csv = tmp_path / "bad.csv"
    csv.write_text(content)
    with pytest.raises(ConfigurationError, match=message):
        PathTrajectory.from_csv(csv)


def test_path_csv_missing_and_unreadable(tmp_path):
    with pytest.raises(ConfigurationError, match="does not exist"):
        PathTrajectory.from_csv(tmp_path / "nope.csv")
    binary = tmp_path / "binary.csv"
    binary.write_bytes(b"\xff\xfe\x00\x81garbage")
    with pytest.raises(ConfigurationError, match="cannot be read"):
        PathTrajectory.from_csv(binary)
    with pytest.raises(ConfigurationError, match="cannot be read"):
        PathTrajectory.from_csv(tmp_path)  # a folder
