"""Properties every law must have, and the laws' own closed forms and identities."""

import copy
import functools

import numpy as np
import pinocchio as pin
import pytest

from telemanip.controllers import CONTROLLERS, make_controller, tuning
from telemanip.errors import ConfigurationError
from telemanip.model.signals import JointReference, Measurement
from telemanip.sim.servo import ServoConfig
from telemanip.studies.experiment import ExperimentConfig, build_simulation

IDEAL = ServoConfig("ideal")

#: The ideal loop's bandwidth [rad/s]: its tests check a law's algebra at the gains that loop allows.
IDEAL_OMEGA = 150.0


def _random_configuration(robot, rng):
    return rng.uniform(robot.joint_lower, robot.joint_upper) * 0.8


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_zero_error_at_rest_gives_the_nominal_gravity_torque(name, robot, rng):
    """With q = q_d and every velocity and acceleration zero, the only torque left is g_hat(q)."""
    for _ in range(5):
        q = _random_configuration(robot, rng)
        controller = make_controller(name, robot)
        reference = JointReference(q.copy(), np.zeros(6), np.zeros(6), np.zeros(3))
        tau = controller(Measurement(0.0, q, np.zeros(6)), reference)
        np.testing.assert_allclose(tau, robot.gravity(q), atol=1e-9, err_msg=name)


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_every_law_declares_valid_defaults_with_units(name, robot):
    cls = CONTROLLERS[name]
    assert cls.gains_spec, name
    for gain in cls.gains_spec:
        assert gain.unit and gain.description
        values = gain.validate(gain.default)
        assert np.all((values >= gain.low) & (values <= gain.high))


@pytest.mark.parametrize(
    ("gains", "named"),
    [
        ({"K_D": -1.0}, "-1.0"),
        ({"K_D": [1.0, 2.0]}, "[1.0, 2.0]"),
        ({"K_D": float("nan")}, "nan"),
        ({"lambda": 1e9}, "1000000000.0"),
        ({"Kp": 100.0}, "'Kp'"),
    ],
)
def test_bad_gains_are_refused_with_the_value_in_the_message(gains, named, robot):
    with pytest.raises(ConfigurationError, match=named.replace("[", r"\[").replace("]", r"\]")):
        make_controller("afsmc_ctc", robot, **gains)


#: The gains that close the feedback loop, where 0 would leave the arm without it.
FEEDBACK_GAINS = {"lambda", "K_D", "Kp", "Kv", "Kd"}


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_a_feedback_gain_refuses_its_lowest_value_and_the_others_accept_theirs(name, robot):
    """The gain's own check (every caller goes through it) refuses 0 for a feedback gain, with unit and range."""
    for gain in CONTROLLERS[name].gains_spec:
        assert gain.low_open == (gain.name in FEEDBACK_GAINS), (name, gain.name)
        if gain.low_open:
            at_low = [1.0] * 6
            at_low[4] = gain.low
            with pytest.raises(ConfigurationError) as refused:
                gain.validate(at_low)
            assert f"gain {gain.name} = {gain.low!r} {gain.unit} at joint 5 is outside (" in str(refused.value)
            with pytest.raises(ConfigurationError, match=r"of trial 1 is outside \("):
                make_controller(name, robot, trials=2, **{gain.name: np.column_stack([[1.0] * 6, at_low])})
            assert gain.interval().startswith("(")
        else:
            np.testing.assert_array_equal(gain.validate(gain.low), np.full(6, gain.low))
            assert gain.interval().startswith("[")


def test_bad_gain_set_while_running_keeps_the_old_value(robot):
    controller = make_controller("smc_ctc", robot)
    before = controller.gains["K"].copy()
    with pytest.raises(ConfigurationError, match="-3.0"):
        controller.set_gain("K", -3.0)
    np.testing.assert_array_equal(controller.gains["K"], before)


def test_tuning_constants_match_the_model(robot, kinematics):
    """The bandwidth rule's inputs are recomputed from the model and the drive data."""
    q = kinematics.home()
    np.testing.assert_allclose(np.diag(robot.mass_matrix(q)), tuning.NOMINAL_INERTIA_AT_HOME, atol=6e-4)
    np.testing.assert_allclose(robot.gravity(q), tuning.GRAVITY_AT_HOME, atol=6e-3)
    coulomb = np.maximum(np.abs(robot.drive.coulomb_positive), np.abs(robot.drive.coulomb_negative))
    np.testing.assert_allclose(coulomb, tuning.COULOMB_BOUND, atol=6e-3)
    # K_D puts the s-pole at 2 omega on every joint: K_D / M_jj = 2 omega within the rounding
    ratio = np.array(tuning.damping_gain()) / np.diag(robot.mass_matrix(q))
    np.testing.assert_allclose(ratio, 2 * tuning.OMEGA, rtol=5e-3)  # 3 significant figures: <= 0.5 %


def _fast_config(**changes):
    return ExperimentConfig(**{"duration": 4.0, **changes})


def test_adaptation_lowers_the_error_against_the_same_law_without_it():
    """afsmc_ctc against itself with both adaptations off, same plant, same disturbance, realistic loop."""
    adaptive = build_simulation(_fast_config(controller="afsmc_ctc"))
    frozen = build_simulation(
        _fast_config(controller="afsmc_ctc", gains={"Gamma": 0.0, "gamma_coulomb": 0.0}), adaptive.reference
    )
    m_adaptive = adaptive.run(4.0)
    m_frozen = frozen.run(4.0)
    assert m_adaptive.tip_error_max_mm < 0.5 * m_frozen.tip_error_max_mm
    assert np.all(np.array(m_adaptive.joint_error_mean_rad[:3]) < 0.2 * np.array(m_frozen.joint_error_mean_rad[:3]))


def test_slotine_li_adaptation_lowers_the_error():
    """The adaptation alone: the disturbance-observer term, which takes over part of its work, is off in both."""
    adaptive = build_simulation(_fast_config(controller="slotine_li", gains={"dob": 0.0}))
    frozen = build_simulation(
        _fast_config(controller="slotine_li", gains={"gamma_inertial": 0.0, "gamma_friction": 0.0, "dob": 0.0}),
        adaptive.reference,
    )
    assert adaptive.run(4.0).tip_error_max_mm < 0.5 * frozen.run(4.0).tip_error_max_mm


class _ConstantTorque:
    """A supervisor hook that adds an unknown constant torque: the plant's unmodelled part."""

    def __init__(self, torque):
        self.torque = np.asarray(torque, float)

    def __call__(self, measurement, reference, tau):
        return tau + self.torque


def test_afsmc_lyapunov_function_decreases_outside_the_boundary_layer():
    """V = 1/2 s^T M s + 1/2 sum theta_tilde^T theta_tilde / Gamma along a run from an initial error.

    The plant differs from the nominal model by 10 % in masses and inertias and by a constant
    unknown torque d. A constant is exactly representable by the normalised basis (it sums to 1),
    so the ideal weights are theta* = -d on every set and the ideal Coulomb levels c* = 0. While
    every joint is outside its boundary layer, V must not increase from one step to the next.
    The proof assumes the true state and a torque acting at once: the ideal servo loop.
    """
    d = np.array([6.0, -5.0, 3.0, 0.4, -0.3, 0.2])
    config = ExperimentConfig(
        controller="afsmc_ctc",
        uncertainty=0.1,
        friction=False,
        disturbance="none",
        duration=0.3,
        servo=IDEAL,
        gains=tuning.rule_gains("afsmc_ctc", IDEAL_OMEGA),
    )
    simulation = build_simulation(config)
    simulation.hooks.append(_ConstantTorque(d))
    plant, law = simulation.plant, simulation.controller
    plant.reset(plant.q + np.array([0.004, -0.003, 0.004, 0.004, -0.004, 0.004]))
    gamma, gamma_c, phi = law.gains["Gamma"], law.gains["gamma_coulomb"], law.gains["phi"]
    theta_star = -d * np.ones_like(law.theta)  # (terms, 6): every set of joint j at -d_j

    def lyapunov():
        k = plant.steps
        ref = simulation.reference.at(k)
        e, e_dot = ref.q - plant.q, ref.qd - plant.v
        s = e_dot + law.gains["lambda"] * e
        M = plant.robot.mass_matrix(plant.q)
        tilde = law.theta - theta_star
        return 0.5 * s @ M @ s + 0.5 * np.sum(tilde**2 / gamma) + 0.5 * np.sum(law.coulomb**2 / gamma_c), s

    v_previous, s = lyapunov()
    v_start, checked = v_previous, 0
    for _ in range(300):
        simulation.step()
        v, s_next = lyapunov()
        if np.all(np.abs(s) > phi):
            assert v <= v_previous * (1 + 1e-9), f"V rose from {v_previous} to {v} at t = {plant.t:.3f} s"
            checked += 1
        v_previous, s = v, s_next
    assert checked >= 20  # the check covered a real stretch of the run
    assert v_previous < 0.5 * v_start


def test_slotine_li_regressor_identities(robot, rng):
    """Y(q, qd, qd_r = qd, qdd) theta_nominal + armature qdd = rnea(q, qd, qdd); C(q, v) w is symmetric
    in (v, w); and w^T (M' - 2 C) w = 0 with M' by central differences (Christoffel C)."""
    law = make_controller("slotine_li", robot)
    model, data = robot.model, robot.model.createData()
    theta = law.theta
    armature = np.array(model.armature)
    zero = np.zeros(6)
    for _ in range(5):
        q = _random_configuration(robot, rng)
        v, w, a = rng.normal(size=(3, 6))
        Y = law.regressor(q, v, v, a, zero)
        np.testing.assert_allclose(Y @ theta + armature * a, pin.rnea(model, data, q, v, a), atol=1e-9)

        def coriolis(v1, w1, q=q):  # C(q, v1) w1 from the law's regressor
            return law.regressor(q, v1, w1, zero, zero) @ theta - robot.gravity(q)

        np.testing.assert_allclose(coriolis(v, w), coriolis(w, v), atol=1e-9)
        h = 1e-6
        m_dot = (robot.mass_matrix(q + h * v) - robot.mass_matrix(q - h * v)) / (2 * h)

        c_matrix = np.column_stack([coriolis(v, e) for e in np.eye(6)])
        skew = m_dot - 2 * c_matrix
        np.testing.assert_allclose(skew, -skew.T, atol=1e-6)


def _run_and_switch(first, switch_at=800):
    # the ideal loop: the torque a law computes is the one the plant applies in the same step
    config = ExperimentConfig(controller=first, duration=1.5, servo=IDEAL, gains=tuning.rule_gains(first, IDEAL_OMEGA))
    simulation = build_simulation(config)
    torques = []
    for _ in range(switch_at):
        simulation.step()
        torques.append(simulation.plant.last_torque.copy())
    return simulation, torques


@pytest.mark.parametrize(
    ("first", "second"), [("pd_ctc", "afsmc_ctc"), ("afsmc_ctc", "smc_ctc"), ("smc_ctc", "fuzzy_smc_ctc")]
)
def test_switching_laws_mid_run_is_bumpless(first, second):
    """At the switch the torque jumps by no more than the two laws differ at that instant
    (plus the old law's own step-to-step change); the plant is not reset."""
    simulation, torques = _run_and_switch(first)
    t_before, q_before = simulation.plant.t, simulation.plant.q.copy()
    new_law = make_controller(second, simulation.controller.model, **tuning.rule_gains(second, IDEAL_OMEGA))
    old_law_copy = copy.deepcopy(simulation.controller)
    measurement = simulation.plant.measure()
    reference = simulation.reference.at(simulation.plant.steps)
    tau_new = copy.deepcopy(new_law)(measurement, reference)
    tau_old = old_law_copy(measurement, reference)
    simulation.set_controller(new_law)
    assert simulation.plant.t == t_before
    np.testing.assert_array_equal(simulation.plant.q, q_before)
    simulation.step()
    applied = simulation.plant.last_torque
    np.testing.assert_allclose(applied, tau_new, atol=1e-9)
    jump = np.abs(applied - torques[-1])
    bound = np.abs(tau_new - tau_old) + np.abs(tau_old - torques[-1]) + 1e-9
    assert np.all(jump <= bound)
    for _ in range(300):
        simulation.step()
    assert simulation.summary().tip_error_max_mm < 1.0


def test_adaptive_state_is_kept_across_a_switch_and_reset_on_request():
    simulation, _ = _run_and_switch("afsmc_ctc")
    adaptive = simulation.controller
    learned = adaptive.theta.copy()
    assert np.abs(learned).max() > 0.1  # it did learn something worth keeping
    simulation.set_controller(make_controller("smc_ctc", adaptive.model))
    for _ in range(100):
        simulation.step()
    simulation.set_controller(adaptive)
    np.testing.assert_array_equal(adaptive.theta, learned)
    adaptive.reset()
    assert not adaptive.theta.any()


TARGET_CASES = [(0.020, 4.0, 0.100, 0), (0.030, 3.0, 0.080, 3)]


@functools.cache
def _afsmc_on(radius, period, depth, seed):
    """The run's metrics, once per case: the joint-error, tip and RCM tests read the same run."""
    config = ExperimentConfig(controller="afsmc_ctc", radius=radius, period=period, depth=depth, seed=seed)
    assert config.servo.profile == "realistic"
    return build_simulation(config).run(config.duration)


@pytest.mark.parametrize(("radius", "period", "depth", "seed"), TARGET_CASES)
def test_afsmc_meets_the_joint_error_saturation_and_chattering_targets(radius, period, depth, seed):
    """The issue's targets on the realistic servo loop (encoder angles, observer, one-sample delay,
    0.5 ms current loop) under 20 % uncertainty, unmodelled friction and the sine disturbance."""
    m = _afsmc_on(radius, period, depth, seed)
    assert np.all(np.array(m.joint_error_mean_rad[:3]) <= np.array([0.004953, 0.003322, 0.00165]) / 10)
    assert m.saturated_fraction == 0.0
    assert m.chattering_Nm <= 0.5


def _finite(value: float) -> float:
    """``value``, or a ValueError (not an AssertionError, which would pass as the expected miss) if NaN or inf."""
    if not np.isfinite(value):
        raise ValueError(f"the metric is {value}: the run diverged")
    return value


def _missed(case: tuple, reason: str):
    """A target case that is not met: a strict xfail that only a missed target (an AssertionError) satisfies."""
    return pytest.param(*case, marks=pytest.mark.xfail(strict=True, raises=AssertionError, reason=reason))


# Only a missed target is the expected failure (raises=AssertionError): a crash, a NaN or a
# configuration error fails the test, and each target and case is its own test, so one met target XPASSes.
@pytest.mark.parametrize(
    ("radius", "period", "depth", "seed"),
    [
        _missed(TARGET_CASES[0], "not met on the realistic loop: 0.30 mm (docs/comparison.md)"),
        _missed(TARGET_CASES[1], "not met on the realistic loop: 0.39 mm (docs/comparison.md)"),
    ],
)
def test_afsmc_meets_the_tip_target(radius, period, depth, seed):
    assert _finite(_afsmc_on(radius, period, depth, seed).tip_error_max_mm) <= 0.25


@pytest.mark.parametrize(
    ("radius", "period", "depth", "seed"),
    [TARGET_CASES[0], _missed(TARGET_CASES[1], "not met on the realistic loop: 0.35 mm (docs/comparison.md)")],
)
def test_afsmc_meets_the_rcm_target(radius, period, depth, seed):
    assert _finite(_afsmc_on(radius, period, depth, seed).rcm_error_max_mm) <= 0.25


def test_pure_switching_law_chatters_and_the_boundary_layer_does_not():
    """In the ideal loop the boundary layer removes the sign law's chattering (over 100 times less);
    in the realistic one the encoder noise through K_D leaves the layer some, the sign law still
    chatters over 10 times more."""
    for servo, ratio in ((IDEAL, 100.0), (ServoConfig(), 10.0)):
        sign = build_simulation(_fast_config(controller="smc_ctc", gains={"phi": 0.0}, duration=2.0, servo=servo))
        layer = build_simulation(_fast_config(controller="smc_ctc", duration=2.0, servo=servo), sign.reference)
        m_sign, m_layer = sign.run(2.0), layer.run(2.0)
        assert m_sign.torque_ripple_Nm > ratio * m_layer.torque_ripple_Nm
        assert m_sign.chattering_Nm > ratio * m_layer.chattering_Nm
