"""The servo loop: delay, current loop, encoder quantum, configuration errors, trial broadcasting."""

import math

import numpy as np
import pytest

from telemanip.errors import ConfigurationError
from telemanip.sim.plant import Plant, PlantConfig
from telemanip.sim.servo import CurrentLoop, DelayLine, Encoder, ServoConfig, ServoLoop

#: Encoder counts per joint degree of the PUMA 560 (comp.robotics, 1990), typed in from the source.
COUNTS_PER_DEGREE = (173.92, 239.59, 149.18, 211.21, 199.79, 106.51)


def _servo(robot, delay: int, tau: float, substeps: int = 4) -> ServoLoop:
    plant = Plant(robot, PlantConfig(substeps=substeps, friction=False, joint_stops=False), np.zeros(6))
    config = ServoConfig("realistic", delay_steps=delay, current_loop_tau=tau, substeps=substeps)
    return ServoLoop(plant, config.resolved(robot.drive))


@pytest.mark.parametrize("delay", [0, 1, 3])
def test_a_torque_step_acts_exactly_d_samples_later(robot, delay):
    servo = _servo(robot, delay, tau=0.0)
    hold, step = np.full(6, 1.0), np.array([2.0, -3.0, 1.5, 0.2, -0.1, 0.05])
    delivered = []
    for k in range(10):
        servo.step(hold if k < 4 else step)
        delivered.append(servo.plant.last_torque.copy())
    for k, torque in enumerate(delivered):
        expected = hold if k < 4 + delay else step
        np.testing.assert_array_equal(torque, expected)


def test_the_current_loop_step_response_is_one_minus_exp_of_minus_t_over_tau():
    tau, dt, substeps = 0.5e-3, 1e-3, 4
    h = dt / substeps
    loop = CurrentLoop(tau, h, substeps)
    loop.output = np.zeros(6)  # at rest, then a unit step in the command
    for k in range(1, 11):
        means = loop.substep_torques(np.ones(6))
        t_end = k * dt
        assert loop.output == pytest.approx(np.full(6, 1.0 - math.exp(-t_end / tau)), abs=1e-6)
        for i in range(substeps):
            t0 = (k - 1) * dt + i * h
            # mean of 1 - exp(-t / tau) over [t0, t0 + h], integrated by hand
            mean = 1.0 - tau / h * (math.exp(-t0 / tau) - math.exp(-(t0 + h) / tau))
            assert means[i] == pytest.approx(np.full(6, mean), abs=1e-6)


def test_the_plant_receives_the_lagged_torque_of_the_drive_data(robot):
    servo = _servo(robot, delay=0, tau=robot.drive.current_loop_time_constant)
    assert servo.config.current_loop_tau == 0.5e-3  # drive.json's stated assumption
    servo.step(np.zeros(6))
    servo.step(np.full(6, 4.0))
    tau, dt = 0.5e-3, 1e-3
    # mean over the period of 4 (1 - exp(-t / tau)) for t in [0, dt]
    expected = 4.0 * (1.0 - tau / dt * (1.0 - math.exp(-dt / tau)))
    np.testing.assert_allclose(servo.plant.last_torque, expected, rtol=1e-12)


def test_the_encoder_quantum_matches_the_counts_per_degree(robot):
    quantum = np.deg2rad(1.0) / np.array(COUNTS_PER_DEGREE)
    np.testing.assert_allclose(robot.drive.encoder_resolution, quantum, rtol=1e-12)
    assert robot.drive.encoder_resolution[0] == pytest.approx(1.0035e-4, rel=1e-4)  # DESIGN.md section 9
    encoder = Encoder(robot.drive.encoder_resolution)
    n = np.array([3, -7, 120, 0, -1, 55])
    np.testing.assert_allclose(encoder.read((n + 0.49) * quantum), n * quantum, rtol=1e-12)
    np.testing.assert_allclose(encoder.read((n + 0.51) * quantum), (n + 1) * quantum, rtol=1e-12)
    servo = _servo(robot, 1, 0.0)
    servo.plant.reset(np.array([0.1, -0.2, 0.3, 0.4, -0.5, 0.6]))
    counts = servo.angles() / quantum
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-9)
    assert np.all(np.abs(servo.angles() - servo.plant.q) <= 0.5 * quantum + 1e-15)


def test_pieces_broadcast_over_a_trailing_trial_axis(robot):
    rng = np.random.default_rng(3)
    q = rng.normal(size=(6, 5))
    encoder = Encoder(robot.drive.encoder_resolution)
    batched = encoder.read(q)
    for n in range(5):
        np.testing.assert_array_equal(batched[:, n], encoder.read(q[:, n]))
    loop, single = CurrentLoop(0.5e-3, 2.5e-4, 4), CurrentLoop(0.5e-3, 2.5e-4, 4)
    line = DelayLine(2)
    for k in range(4):
        means = loop.substep_torques(q * k)
        np.testing.assert_allclose(means[:, :, 2], single.substep_torques(q[:, 2] * k), rtol=1e-15)
        assert line(q * k).shape == (6, 5)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"profile": "perfect"}, "'perfect'"),
        ({"delay_steps": -1}, "-1"),
        ({"delay_steps": 1.5}, "1.5"),
        ({"current_loop_tau": float("nan")}, "nan"),
        ({"current_loop_tau": -1e-3}, "-0.001"),
        ({"substeps": 0}, "0"),
        ({"estimator_params": (("bandwidth", float("inf")),)}, "inf"),
    ],
)
def test_bad_servo_settings_name_the_value(changes, message):
    with pytest.raises(ConfigurationError, match=message):
        ServoConfig(**changes)


def test_profiles_resolve_to_their_defaults(robot):
    ideal = ServoConfig("ideal").resolved(robot.drive, "observer")
    assert (ideal.delay_steps, ideal.current_loop_tau, ideal.substeps, ideal.quantize) == (0, 0.0, 1, False)
    assert ideal.velocity_estimator == "none"
    realistic = ServoConfig().resolved(robot.drive, "levant")
    assert (realistic.delay_steps, realistic.current_loop_tau, realistic.substeps) == (1, 0.5e-3, 4)
    assert realistic.quantize is True and realistic.velocity_estimator == "levant"


def test_a_servo_record_reads_back_to_the_same_configuration():
    config = ServoConfig("realistic", delay_steps=2, current_loop_tau=2.5e-4, velocity_estimator="levant")
    config = ServoConfig(**{**config.__dict__, "estimator_params": (("L", 8.0),)})
    assert ServoConfig.from_dict(config.to_dict()) == config
    assert ServoConfig.from_dict(ServoConfig("ideal").to_dict()) == ServoConfig("ideal")
    with pytest.raises(ConfigurationError, match="'gain'"):
        ServoConfig.from_dict({"profile": "ideal", "gain": 3})
    with pytest.raises(ConfigurationError, match="-1"):
        ServoConfig.from_dict({"profile": "ideal", "delay_steps": -1})
