"""Master side: relative mapping, clutch, scale, limits, tremor filter, and the live joint reference."""

import numpy as np
import pytest

from telemanip.engine.live_reference import TeleopReference
from telemanip.engine.master import MasterLimits, MasterMapping
from telemanip.engine.tip_filter import TipFilter, filter_gain
from telemanip.errors import ConfigurationError
from telemanip.model.trocar import default_trocar


@pytest.fixture
def mapping():
    return MasterMapping(default_trocar(), np.array([0.0, 0.0, 0.1]), scale=0.2)


def test_tip_moves_scale_times_the_handle_in_world_directions(mapping):
    trocar = mapping.trocar
    start_world = trocar.to_world(mapping.target)
    handle = mapping.handle_on_tip()
    move = np.array([0.02, -0.01, 0.005])
    target = mapping.update(handle + move)
    np.testing.assert_allclose(trocar.to_world(target) - start_world, 0.2 * move, atol=1e-12)


def test_clutch_holds_the_tip_and_release_reanchors_without_a_jump(mapping):
    handle = mapping.handle_on_tip()
    mapping.update(handle + [0.01, 0.0, 0.0])
    held = mapping.target.copy()
    mapping.set_clutch(True, handle + [0.01, 0.0, 0.0])
    assert np.array_equal(mapping.update(handle + [0.2, 0.1, 0.0]), held)  # handle flies, tip stays
    mapping.set_clutch(False, handle + [0.2, 0.1, 0.0])
    np.testing.assert_allclose(mapping.update(handle + [0.2, 0.1, 0.0]), held, atol=1e-15)  # no jump on release
    after = mapping.update(handle + [0.21, 0.1, 0.0])
    np.testing.assert_allclose(np.linalg.norm(after - held), 0.2 * 0.01, rtol=1e-9)


def test_scale_change_reanchors_and_applies(mapping):
    handle = mapping.handle_on_tip()
    mapping.update(handle + [0.0, 0.01, 0.0])
    before = mapping.target.copy()
    mapping.set_scale(0.5, handle + [0.0, 0.01, 0.0])
    np.testing.assert_allclose(mapping.target, before)
    after = mapping.update(handle + [0.0, 0.03, 0.0])
    np.testing.assert_allclose(np.linalg.norm(after - before), 0.5 * 0.02, rtol=1e-9)
    with pytest.raises(ConfigurationError, match="1.5"):
        mapping.set_scale(1.5, handle)


def test_depth_and_angle_limits_bound_the_target(mapping):
    limits = mapping.limits
    handle = mapping.handle_on_tip()
    axis = mapping.trocar.axis
    deep = mapping.update(handle + 10.0 * axis)  # push far into the patient
    assert np.linalg.norm(deep) == pytest.approx(limits.max_depth) and "max_depth" in mapping.limits_acted
    shallow = mapping.update(handle - 0.3 * axis)  # 60 mm back out at scale 0.2: 40 mm deep
    assert np.linalg.norm(shallow) == pytest.approx(limits.min_depth) and "min_depth" in mapping.limits_acted
    sideways = mapping.update(handle + np.array([5.0, 0.0, 0.0]))
    angle = np.degrees(np.arccos(sideways[2] / np.linalg.norm(sideways)))
    assert angle == pytest.approx(limits.max_angle_deg) and "angle" in mapping.limits_acted
    with pytest.raises(ConfigurationError, match="0.3"):
        MasterLimits(min_depth=0.3, max_depth=0.2)


def test_handle_to_tip_puts_the_handle_on_the_target(mapping):
    mapping.update(mapping.handle_on_tip() + [0.03, 0.0, 0.0])
    np.testing.assert_allclose(mapping.trocar.to_trocar(mapping.handle_on_tip()), mapping.target, atol=1e-12)


def _amplitude_through_filter(frequency_hz, cutoff_hz, dt=1e-3, seconds=6.0):
    filt = TipFilter(np.zeros(3), cutoff_hz=cutoff_hz, max_speed=1e3)
    t = np.arange(int(seconds / dt)) * dt
    out = np.array(
        [filt.step(np.array([1e-3 * np.sin(2 * np.pi * frequency_hz * tk), 0, 0]), dt).position[0] for tk in t]
    )
    return np.abs(out[len(out) // 2 :]).max() / 1e-3  # steady state


@pytest.mark.parametrize("frequency", [0.5, 2.0, 10.0])
def test_tremor_filter_gain_matches_its_closed_form(frequency):
    """|H(j w)| = 1 / (1 + (f / fc)^2) for the critically damped second order."""
    measured = _amplitude_through_filter(frequency, cutoff_hz=2.0)
    assert measured == pytest.approx(filter_gain(frequency, 2.0), rel=0.03)


def test_tremor_is_attenuated_and_deliberate_motion_kept():
    assert filter_gain(10.0, 2.0) < 0.04 and filter_gain(0.5, 2.0) > 0.9


def test_speed_limit_caps_the_tip_speed():
    filt = TipFilter(np.zeros(3), cutoff_hz=20.0, max_speed=0.05)
    speeds = [np.linalg.norm(filt.step(np.array([0.1, 0.0, 0.0]), 1e-3).velocity) for _ in range(4000)]
    assert max(speeds) <= 0.05 + 1e-12
    assert filt.position[0] == pytest.approx(0.1, abs=1e-4)


def test_live_reference_follows_a_target_through_the_trocar(kinematics):
    reference = TeleopReference(kinematics, 1e-3)
    target = reference.target + np.array([0.01, -0.005, 0.01])
    reference.set_target(target)
    for k in range(1, 3001):
        sample = reference.at(k)
    np.testing.assert_allclose(sample.tip, target, atol=1e-6)
    assert kinematics.rcm_error(sample.q) < 1e-9
    np.testing.assert_allclose(kinematics.tip_position(sample.q), sample.tip, atol=1e-9)


def test_live_reference_velocity_is_consistent_with_its_positions(kinematics):
    """qd of each sample matches the finite difference of q (the IK and the Jacobian agree), every step solved."""
    reference = TeleopReference(kinematics, 1e-3, cutoff_hz=1.0, interpolation_steps=1)
    reference.set_target(reference.target + np.array([0.0, 0.01, 0.0]))
    samples = [reference.at(k) for k in range(1, 400)]
    for a, b in zip(samples[100:110], samples[101:111], strict=True):
        # the filter steps p(k+1) = p(k) + dt v(k+1), so the backward difference of q is J+ v(k+1) taken
        # at the step's midpoint instead of its end: equal to b.qd up to dt |qd|^2 |dJ+/dq|, ~1e-4 of |qd|
        scale = np.abs(b.qd).max()
        np.testing.assert_allclose((b.q - a.q) / 1e-3, b.qd, atol=5e-4 * scale)


def test_the_interpolated_reference_integrates_its_velocity_and_acceleration(kinematics):
    """Between the knots of a 4-step cycle, q and qd are the integrals of qd and qdd (trapezoid rule)."""
    dt = 1e-3
    reference = TeleopReference(kinematics, dt, cutoff_hz=1.0, interpolation_steps=4)
    reference.set_target(reference.target + np.array([0.0, 0.01, 0.0]))
    samples = [reference.at(k) for k in range(1, 400)]
    qdd = np.array([s.qdd for s in samples])
    for k in range(100, 140):
        a, b = samples[k], samples[k + 1]
        # the trapezoid rule errs by dt^2 / 12 max|d3f/dt3|; that of q is qdd's rate, of qd qdd's second rate:
        # each bounded by twice the largest difference quotient over the window (piecewise polynomials)
        jerk = np.abs(np.diff(qdd[k - 2 : k + 4], axis=0)).max() / dt
        snap = np.abs(np.diff(qdd[k - 2 : k + 4], n=2, axis=0)).max() / dt**2
        np.testing.assert_allclose((b.q - a.q) / dt, 0.5 * (a.qd + b.qd), rtol=0, atol=dt**2 / 6 * jerk + 1e-12)
        np.testing.assert_allclose((b.qd - a.qd) / dt, 0.5 * (a.qdd + b.qdd), rtol=0, atol=dt**2 / 6 * snap + 1e-9)
    assert np.abs(samples[120].qd).max() > 1e-2  # it moved [rad/s]


def test_unreachable_target_is_clamped_and_hold_freezes(kinematics):
    reference = TeleopReference(kinematics, 1e-3, max_speed=1.0)
    reference.set_target(np.array([0.0, 0.0, 0.6]))  # past the trocar's depth limit
    for k in range(1, 2001):
        sample = reference.at(k)
    assert np.linalg.norm(sample.tip) <= kinematics.trocar.limits.max_depth + 1e-9
    assert not sample.qd.any()
    reference.hold(2001, sample.q)
    reference.set_target(np.array([0.0, 0.0, 0.1]))
    for k in range(2001, 2100):
        held = reference.at(k)
    np.testing.assert_array_equal(held.q, sample.q)
