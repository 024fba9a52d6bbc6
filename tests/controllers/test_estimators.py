"""Velocity estimators: convergence on the exact model, output noise against closed forms, registry errors."""

import numpy as np
import pytest
from scipy.linalg import solve_discrete_lyapunov

from telemanip.controllers.estimators import (
    ESTIMATORS,
    BackwardDifference,
    LevantDifferentiator,
    ModelObserver,
    make_estimator,
    observer_gain,
)
from telemanip.controllers.estimators.levant import LAMBDA0
from telemanip.errors import ConfigurationError
from telemanip.sim.servo import ServoConfig
from telemanip.studies.experiment import ExperimentConfig, build_simulation

DT = 1e-3
VELOCITY = np.array([0.3, -0.2, 0.1, 0.05, -0.4, 0.7])  # [rad/s]
Q0 = np.array([0.1, 0.5, -1.0, 0.0, 0.3, 0.0])


def _ramp(estimator, steps: int, noise: float = 0.0, seed: int = 0) -> np.ndarray:
    """Velocity estimates [rad/s] on a constant-velocity ramp with white angle noise of std ``noise`` [rad]."""
    rng = np.random.default_rng(seed)
    out = np.empty((steps, 6))
    for k in range(steps):
        q = Q0 + VELOCITY * k * DT + noise * rng.standard_normal(6)
        out[k] = estimator.update(k * DT, q).qd
        estimator.commanded(np.zeros(6))
    return out


def _zero_dynamics(q, v, tau):
    return np.zeros_like(q)


def test_backward_difference_converges_to_a_constant_velocity(robot):
    estimates = _ramp(BackwardDifference(robot, DT), 2000)
    np.testing.assert_allclose(estimates[-1], VELOCITY, rtol=1e-9)


def test_backward_difference_noise_matches_its_closed_form(robot):
    sigma, cutoff = 3e-5, 50.0
    estimates = _ramp(BackwardDifference(robot, DT, cutoff_hz=cutoff), 100_000, noise=sigma, seed=1)
    alpha = 1.0 - np.exp(-2.0 * np.pi * cutoff * DT)
    # the filter's response to the differenced noise has squared sum 2 / (2 - alpha)
    expected = sigma * alpha / DT * np.sqrt(2.0 / (2.0 - alpha))
    np.testing.assert_allclose((estimates[1000:] - VELOCITY).std(axis=0), expected, rtol=0.03)


def test_observer_gain_places_a_triple_pole_at_exp_minus_omega_t():
    omega = 150.0
    gain = observer_gain(omega, DT)
    F = np.array([[1.0, DT, 0.5 * DT**2], [0.0, 1.0, DT], [0.0, 0.0, 1.0]])
    A = (np.eye(3) - np.outer(gain, [1.0, 0.0, 0.0])) @ F
    # the characteristic polynomial of A is (z - p)^3
    np.testing.assert_allclose(np.poly(A), np.poly([np.exp(-omega * DT)] * 3), atol=1e-12)


def test_observer_noise_matches_the_discrete_lyapunov_covariance(robot):
    sigma, omega = 3e-5, 150.0
    observer = ModelObserver(robot, DT, dynamics=_zero_dynamics, bandwidth=omega)
    estimates = _ramp(observer, 100_000, noise=sigma, seed=2)
    gain = observer_gain(omega, DT)
    F = np.array([[1.0, DT, 0.5 * DT**2], [0.0, 1.0, DT], [0.0, 0.0, 1.0]])
    A = (np.eye(3) - np.outer(gain, [1.0, 0.0, 0.0])) @ F
    covariance = solve_discrete_lyapunov(A, sigma**2 * np.outer(gain, gain))
    np.testing.assert_allclose((estimates[1000:] - VELOCITY).std(axis=0), np.sqrt(covariance[1, 1]), rtol=0.03)


def test_levant_chatters_by_exactly_lambda0_l_t_per_sample(robot):
    L = 5.0
    estimates = _ramp(LevantDifferentiator(robot, DT, L=L), 20_000, noise=3e-5, seed=3)
    steps = np.abs(np.diff(estimates[2000:], axis=0))
    np.testing.assert_allclose(steps, LAMBDA0 * L * DT, rtol=1e-9)
    np.testing.assert_allclose(estimates[2000:].mean(axis=0), VELOCITY, atol=LAMBDA0 * L * DT)


def _exact_model_errors(name: str) -> tuple[float, float]:
    """Worst |velocity estimate - true velocity| after 0.5 s on the exact model, and the peak speed [rad/s]."""
    config = ExperimentConfig(
        controller="pd_ctc",
        uncertainty=0.0,
        friction=False,
        disturbance="none",
        duration=1.5,
        gains={"Kp": 1600.0, "Kv": 100.0},
        servo=ServoConfig("realistic", quantize=False, velocity_estimator=name),
    )
    simulation = build_simulation(config)
    estimator = simulation.estimator
    errors, speeds = [], []
    update = estimator.update

    def checked(t, q):
        measurement = update(t, q)
        errors.append(np.abs(measurement.qd - simulation.plant.v).max())
        speeds.append(np.abs(simulation.plant.v).max())
        return measurement

    estimator.update = checked
    simulation.run(config.duration)
    return max(errors[500:]), max(speeds)


def test_each_estimator_converges_on_the_exact_model():
    observer_error, speed = _exact_model_errors("observer")
    # the observer's model is the plant's; what is left is the current-loop lag and the
    # plant's sub-steps, which the model does not carry
    assert speed > 0.3 and observer_error < 1e-3 * speed
    levant_error, _ = _exact_model_errors("levant")
    assert levant_error < 2.0 * LAMBDA0 * 5.0 * DT  # of order L T, Levant's accuracy without noise
    difference_error, _ = _exact_model_errors("backward_difference")
    assert observer_error < difference_error < 0.02 * speed  # a lag of about 1/(2 pi 50 Hz)


def test_unknown_estimator_and_bad_parameter_name_the_value(robot):
    with pytest.raises(ConfigurationError, match="'kalman'"):
        make_estimator("kalman", robot, DT)
    with pytest.raises(ConfigurationError, match="'bandwidth'"):
        make_estimator("levant", robot, DT, bandwidth=10.0)
    with pytest.raises(ConfigurationError, match="-5.0"):
        make_estimator("observer", robot, DT, bandwidth=-5.0)
    assert set(ESTIMATORS) == {"backward_difference", "observer", "levant"}
