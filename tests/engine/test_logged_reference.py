"""The logged joint reference as a reference source: the samples bit for bit, a spline between, restarts at rest."""

import numpy as np

from telemanip.engine.logged_reference import LoggedReference

DT = 1e-3  # control period [s]
T = np.arange(51) * 0.01  # a 100 Hz log of 0.5 s [s]
A = np.array([0.3, -0.2, 0.1, 0.4, -0.5, 0.6])  # [rad/s^2]
C = np.array([0.5, 0.9, -3.1, 0.0, -0.8, 0.1])  # [rad]


def quadratic(t):
    """A joint path from rest, C + A t^2: a clamped cubic spline with its true end slopes is this exactly."""
    return C + A * t**2, 2.0 * A * t, 2.0 * A


def test_a_segment_from_rest_is_met_between_its_samples_and_carried_on_past_the_last_one():
    q = np.array([quadratic(t)[0] for t in T])
    tip = np.column_stack([np.zeros((len(T), 2)), 0.1 + 0.01 * T])
    reference = LoggedReference(T, q, tip, DT, restarts=(505,))  # the session restarted 5 ms after the last sample
    # the spline rests at the start, ends with the last three samples' slope (exact for a quadratic)
    # and carries on along it: the quadratic at every step up to the restart, to rounding. Angles of
    # 3 rad carry 7e-16 rad of it; the spline's slopes and curvatures divide differences of them by
    # h = 10 ms and h^2, so 1e-13 rad/s and 1e-11 rad/s^2 a step: ten times that is allowed for the
    # tridiagonal solve's few dozen operations. At the first sample itself the reference rests,
    # acceleration 0, as a path does at its start (PathTrajectory).
    tolerances = (1e-14, 1e-12, 1e-10)  # [rad], [rad/s], [rad/s^2]
    for step in range(1, 505):
        expected = quadratic(step * DT)
        got = reference.at(step)
        for value, want, atol in zip((got.q, got.qd, got.qdd), expected, tolerances, strict=True):
            np.testing.assert_allclose(value, want, rtol=0.0, atol=atol, err_msg=f"step {step}")
    for k, t in enumerate(T):  # a logged instant is its sample, bit for bit
        assert np.array_equal(reference.at(int(round(t / DT))).q, q[k])


def test_a_restart_begins_a_segment_that_holds_its_first_sample_until_its_first_instant():
    q = np.array([quadratic(t)[0] for t in T])
    q[30:] = q[30] + 0.01  # the session held the arm 10 mrad off from 0.30 s on (a fault's hold)
    tip = np.tile([0.0, 0.0, 0.1], (len(T), 1))
    reference = LoggedReference(T, q, tip, DT, restarts=(296,))
    assert reference.restarts == (296,)
    for step in range(296, 520):  # from the restart's step on: the held sample, at rest, exactly
        held = reference.at(step)
        assert np.array_equal(held.q, q[30]) and not held.qd.any() and not held.qdd.any()
    before = reference.at(295)  # the segment before: carried on along its last slope, not the hold
    np.testing.assert_allclose(before.qd, quadratic(0.295)[1], rtol=0.0, atol=1e-12)  # [rad/s], as above
