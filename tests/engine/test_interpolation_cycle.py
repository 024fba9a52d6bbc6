"""The interpolation cycle: quintic Hermite joint setpoints between exact knots of the live reference."""

import math

import numpy as np
import pytest

from telemanip.engine.interpolation_cycle import Knot, QuinticJointInterpolation
from telemanip.engine.live_reference import TeleopReference
from telemanip.errors import ConfigurationError
from telemanip.model.signals import JointReference

DT = 1e-3


def _knot(t: float, f, df, ddf) -> Knot:
    """A knot whose nine coordinates (six joints, three tip) are f, scaled per coordinate."""
    scale = np.arange(1.0, 10.0)
    reference = JointReference(scale[:6] * f(t), scale[:6] * df(t), scale[:6] * ddf(t), scale[6:] * f(t))
    return Knot(reference, scale[6:] * df(t), scale[6:] * ddf(t))


def test_a_quintic_is_reproduced_to_rounding():
    """The quintic Hermite interpolant of a quintic polynomial is the polynomial (closed form)."""
    c = np.array([0.3, -1.2, 4.0, 25.0, -300.0, 900.0])  # coefficients of 1 .. t^5
    f = np.polynomial.Polynomial(c)
    df, ddf = f.deriv(), f.deriv(2)
    steps, t0 = 4, 0.010
    cycle = QuinticJointInterpolation(steps, DT)
    rows = cycle.between(_knot(t0, f, df, ddf), _knot(t0 + steps * DT, f, df, ddf), steps)
    samples = [cycle.sample(row) for row in rows]
    assert len(samples) == steps - 1
    scale = np.arange(1.0, 10.0)
    for i, sample in enumerate(samples, start=1):
        t = t0 + i * DT
        np.testing.assert_allclose(sample.q, scale[:6] * f(t), rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(sample.tip, scale[6:] * f(t), rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(sample.qd, scale[:6] * df(t), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(sample.qdd, scale[:6] * ddf(t), rtol=1e-8, atol=1e-9)


@pytest.mark.parametrize("steps", [2, 4, 8])
def test_the_error_on_a_smooth_curve_stays_under_the_hermite_bound(steps):
    """|f - p| <= h^6 max|f^(6)| / (6! 64) for f = sin(w t), w = 40 rad/s (a 6 Hz motion)."""
    w = 40.0
    f, df, ddf = (lambda t: math.sin(w * t)), (lambda t: w * math.cos(w * t)), (lambda t: -w * w * math.sin(w * t))
    cycle = QuinticJointInterpolation(steps, DT)
    h = steps * DT
    bound = h**6 * w**6 / (math.factorial(6) * 64)
    worst = 0.0
    for t0 in np.linspace(0.0, 0.2, 23):
        rows = cycle.between(_knot(t0, f, df, ddf), _knot(t0 + h, f, df, ddf), steps)
        for i, sample in enumerate(map(cycle.sample, rows), start=1):
            worst = max(worst, abs(sample.q[0] - f(t0 + i * DT)))  # the first coordinate is f itself
    assert 0.0 < worst <= bound
    assert worst > 0.05 * bound  # the bound is near: the interpolation is the quintic, not something coarser


@pytest.mark.parametrize("steps", [0, 51, 2.5, True, "4"])
def test_a_bad_cycle_is_refused_naming_it(steps):
    with pytest.raises(ConfigurationError, match=repr(steps).replace(".", r"\.")):
        QuinticJointInterpolation(steps, DT)


def _stroke(reference: TeleopReference, steps: int) -> list[JointReference]:
    """A hand's strokes: a new target every 20 ms on a 12 mm circle at 0.8 Hz, 8 mm down, then a jump."""
    start = reference.target
    samples = []
    for k in range(1, steps + 1):
        if k % 20 == 1:
            phase = 2.0 * math.pi * 0.8 * k * DT
            offset = [0.012 * math.cos(phase) - 0.012, 0.012 * math.sin(phase), 0.008]
            reference.set_target(start + np.array(offset) + (np.array([0.0, 0.0, 0.01]) if k > 1500 else 0.0))
        samples.append(reference.at(k))
    return samples


def test_the_interpolated_reference_keeps_the_trocar_and_its_tip_between_the_knots(kinematics):
    """On strokes at the speed limit, each interpolated sample's shaft passes the trocar point within 1 um,
    its tip lies within 1 um of where its joints put it, and every fourth sample is a knot (exact)."""
    reference = TeleopReference(kinematics, DT, cutoff_hz=4.0, interpolation_steps=4)
    samples = _stroke(reference, 2000)
    rcm, tip_gap = [], []
    for sample in samples:
        tip, error = kinematics.tip_and_rcm(sample.q)
        rcm.append(error)
        tip_gap.append(float(np.linalg.norm(tip - sample.tip)))
    knots = slice(3, None, 4)  # samples[k] is step k + 1: the knots are the multiples of 4
    assert max(rcm[knots]) < 1e-9 and max(tip_gap[knots]) < 1e-9
    assert max(rcm) < 1e-6 and max(tip_gap) < 1e-6
    assert max(rcm) > 0.0 or max(tip_gap) > 1e-12  # the samples between the knots are interpolated
    speeds = [float(np.linalg.norm(b.tip - a.tip)) / DT for a, b in zip(samples, samples[1:], strict=False)]
    assert max(speeds) > 0.9 * reference.filter.max_speed  # the strokes reach the speed limit [m/s]


def test_the_cycle_lags_the_exact_reference_by_three_steps_at_most(kinematics):
    """The knot is made with the target that has arrived when its cycle starts: the interpolated tip follows
    the every-step reference's within what the tip travels in the cycle's (steps - 1) dt."""
    exact = _stroke(TeleopReference(kinematics, DT, cutoff_hz=4.0, interpolation_steps=1), 2000)
    cycled = _stroke(TeleopReference(kinematics, DT, cutoff_hz=4.0, interpolation_steps=4), 2000)
    gap = max(float(np.linalg.norm(a.tip - b.tip)) for a, b in zip(exact, cycled, strict=True))
    max_speed = 0.05  # the reference's tip speed limit [m/s]
    assert 0.0 < gap <= max_speed * 3 * DT * 1.05  # 5 %: the filter's acceleration over the cycle


def test_a_limit_acts_within_one_cycle(kinematics):
    """A target past the depth limit: the reference names the limit within 4 steps of the every-step one."""
    first = {}
    for steps in (1, 4):
        reference = TeleopReference(kinematics, DT, max_speed=1.0, interpolation_steps=steps)
        reference.set_target(np.array([0.0, 0.0, 0.6]))
        for k in range(1, 2001):
            reference.at(k)
            if reference.limits_acted and steps not in first:
                first[steps] = k
        assert np.linalg.norm(reference.at(2000).tip) <= kinematics.trocar.limits.max_depth + 1e-9
    assert 0 <= first[4] - first[1] < 4
