"""What a program may do to the arm, headless: servo, move, hold and state commands through the handle's pipeline."""

import math

import numpy as np
import pytest

from telemanip.engine.patient_session import PatientSession
from telemanip.engine.program_arm import MOVE_SPEED, roll_about_shaft
from telemanip.errors import ConfigurationError
from telemanip.model.rotations import quaternion_xyzw
from telemanip.sim.planned_move import MinimumJerkMove


@pytest.fixture(scope="module")
def session():
    session = PatientSession()
    session.take_control("API client test", "api")
    return session


def in_program_frame(session, target):
    """A target of the engine's [m] in the holding program's frame (registered at its first setpoint)."""
    return target - session.program.frame_offset


def measured_pose(session):
    q = session.simulation.plant.measure().q
    tip, rotation, _, _ = session.kinematics.tip_frame(q)
    return tip, rotation


def test_roll_about_the_shaft_is_the_kinematics_own_roll_angle(session):
    # an independent derivation: the tool frame's roll as TrocarKinematics measures it in the base frame
    rng = np.random.default_rng(3)
    q = session.kinematics.home()
    for _ in range(5):
        target = np.array([0.0, 0.0, 0.1]) + rng.uniform(-0.02, 0.02, 3)
        q = session.kinematics.solve(target, q)
        q, _ = session.kinematics.roll_about_shaft(q, rng.uniform(-1.0, 1.0))
        tip, rotation, _, _ = session.kinematics.tip_frame(q)
        roll, tilt = roll_about_shaft(rotation, tip / np.linalg.norm(tip))
        assert roll == pytest.approx(session.kinematics.roll_angle(q), abs=1e-9)
        assert tilt < 1e-6  # on the constraint the tool's z axis is the shaft through the trocar


def test_a_servo_cp_of_the_measured_pose_holds_the_tip_still(session):
    session.advance(300)
    tip, rotation = measured_pose(session)
    before = session.simulation.metrics.last_tip.copy()
    for _ in range(300):
        session.program.servo_cp(tip, quaternion_xyzw(rotation))
        session.step()
    moved = np.linalg.norm(session.simulation.metrics.last_tip - before)
    # the measured pose is the encoder's: a quantum (2 pi / 4096 / gear) away from the true one, well under 0.1 mm
    assert moved < 1e-4


def test_servo_cp_goes_through_the_master_limits_and_refuses_jumps(session):
    start = in_program_frame(session, session.teleop_reference.target)
    session.program.servo_cp(start + [0.0, 0.0, 0.015])
    assert in_program_frame(session, session.teleop_reference.target)[2] == pytest.approx(start[2] + 0.015)
    deep = session.mapping.limits.max_depth
    session.teleop_reference.set_target(np.array([0.0, 0.0, deep - 0.005]))
    session.program.servo_cp(in_program_frame(session, np.array([0.0, 0.0, deep + 0.005])))
    assert session.teleop_reference.target[2] == pytest.approx(deep)
    assert "max_depth" in session.mapping.limits_acted
    with pytest.raises(ConfigurationError, match=r"25\.0 mm from the current target"):
        session.program.servo_cp(in_program_frame(session, session.teleop_reference.target) - [0.0, 0.0, 0.025])
    session.program.hold()


def test_a_programs_setpoint_step_reaches_its_target_without_saturating_a_joint():
    session = PatientSession()
    session.take_control("API client step", "api")
    session.advance(300)
    target = session.teleop_reference.target + [0.0, 0.010, 0.0]
    session.program.servo_cp(target)  # a 10 mm step, as a jittery or late stream may give
    session.advance(1500)
    assert [event.message for event in session.events if event.kind == "saturation"] == []
    assert np.linalg.norm(session.simulation.metrics.last_tip - target) < 1e-4


def test_an_orientation_sets_the_roll_about_the_shaft_only(session):
    session.program.hold()
    session.advance(200)
    tip, rotation = measured_pose(session)
    shaft = tip / np.linalg.norm(tip)
    roll_before, _ = roll_about_shaft(rotation, shaft)
    turn = math.radians(20.0)
    c, s = math.cos(turn), math.sin(turn)
    turned = rotation @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # about the tip's own z
    session.program.servo_cp(tip, quaternion_xyzw(turned))
    assert session.program.orientation_note is None  # its z axis is the shaft's
    session.advance(2000)
    tip_after, rotation_after = measured_pose(session)
    roll_after, _ = roll_about_shaft(rotation_after, tip_after / np.linalg.norm(tip_after))
    assert math.remainder(roll_after - roll_before - turn, 2 * math.pi) == pytest.approx(0.0, abs=math.radians(0.5))
    assert np.linalg.norm(tip_after - tip) < 2e-4
    tilted = rotation @ np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])  # 20 deg off the shaft
    session.program.servo_cp(tip_after, quaternion_xyzw(tilted))
    assert "20.0 deg off the shaft" in session.program.orientation_note
    session.program.orientation_note = None
    session.program.hold()


def test_servo_jp_is_accepted_only_where_it_keeps_the_trocar(session):
    q = session.teleop_reference.current.q.copy()
    session.program.servo_jp(q)  # on the constraint: accepted as the tip pose it gives
    off = q.copy()
    off[0] += 0.05
    with pytest.raises(ConfigurationError, match="mm from the trocar point"):
        session.program.servo_jp(off)
    outside = q.copy()
    outside[1] = 10.0
    with pytest.raises(ConfigurationError, match="joint 2 at 573.0 deg is outside"):
        session.program.servo_jp(outside)


def test_a_minimum_jerk_move_starts_and_ends_at_rest():
    move = MinimumJerkMove(np.zeros(3), np.array([0.03, 0.0, 0.0]), start_t=1.0, speed=MOVE_SPEED)
    h = 1e-4
    assert move.duration == pytest.approx(1.875 * 0.03 / MOVE_SPEED)
    for t in (1.0, 1.0 + move.duration):  # finite differences: no speed at either end
        assert np.linalg.norm(move.target(t + h) - move.target(t - h)) / (2 * h) < 1e-6
    middle = 1.0 + move.duration / 2
    peak = np.linalg.norm(move.target(middle + h) - move.target(middle - h)) / (2 * h)
    assert peak == pytest.approx(MOVE_SPEED, rel=1e-6)  # the peak speed it was planned for


def test_move_cp_is_busy_until_the_tip_arrives(session):
    session.program.hold()
    session.advance(100)
    goal = in_program_frame(session, session.teleop_reference.target) + [0.01, -0.01, 0.005]
    session.program.move_cp(goal)
    assert session.program.is_busy
    steps = 0
    while session.program.is_busy and steps < 5000:
        session.step()
        steps += 1
    assert not session.program.is_busy and steps < 5000
    assert np.linalg.norm(in_program_frame(session, session.teleop_reference.current.tip) - goal) < 1e-5
    move = MinimumJerkMove(np.zeros(3), goal - goal + [0.01, -0.01, 0.005], 0.0, MOVE_SPEED)
    assert steps * session.dt >= move.duration


def test_state_commands_follow_crtk(session):
    program = session.program
    assert program.operating_state() == "ENABLED"
    program.state_command("disable")
    session.advance(10)
    assert program.operating_state() == "DISABLED"
    with pytest.raises(ConfigurationError, match="the arm is DISABLED"):
        program.servo_cp(session.teleop_reference.target)
    program.state_command("enable")
    session.advance(10)
    assert program.operating_state() == "ENABLED"
    program.servo_cp(session.teleop_reference.target)
    program.state_command("home")
    assert program.is_busy
    for _ in range(8000):
        session.step()
        if not program.is_busy:
            break
    assert not program.is_busy
    assert np.linalg.norm(session.teleop_reference.current.tip - program.home_tip) < 1e-5


def test_a_program_is_registered_to_the_arm_at_its_first_setpoint_and_streaming_what_it_reads_moves_nothing():
    session = PatientSession()
    session.advance(500)
    grant = session.take_control("API client newcomer", "api")
    session.advance(20)
    held = session.teleop_reference.target.copy()
    tip, rotation = measured_pose(session)
    reach, turn = session.program.encoder_reach(session.simulation.last_measurement.q)
    # a count of every joint at the tip, by finite differences of the tip's position: the bound is the sum of them
    q = session.simulation.last_measurement.q
    counts = session.nominal.drive.encoder_resolution
    steps = [
        np.linalg.norm(
            session.kinematics.tip_frame(q + np.eye(len(q))[j] * counts[j])[0] - session.kinematics.tip_frame(q)[0]
        )
        for j in range(len(q))
    ]
    assert reach == pytest.approx(sum(steps), rel=1e-3)
    assert 0.0 < np.linalg.norm(tip - held) <= reach  # the encoders' view of the held arm: within reach, not on it
    for _ in range(200):
        session.program.servo_cp(tip, quaternion_xyzw(rotation))
        session.advance(2)
    np.testing.assert_array_equal(session.teleop_reference.target, held)  # streaming what it reads moves nothing
    reference_q = session.simulation.reference.at(session.simulation.plant.steps).q
    reported = session.program.in_program_frame(session.kinematics.tip_pose_xyzquat(reference_q, session.program._data))
    np.testing.assert_allclose(reported[:3], tip, atol=1e-9)  # setpoint_cp: the setpoint as the program set it
    from telemanip.crtk.messages import rotation_of

    reported_roll, _ = roll_about_shaft(rotation_of(reported[3:]), tip / np.linalg.norm(tip))
    measured_roll, _ = roll_about_shaft(rotation, tip / np.linalg.norm(tip))
    assert reported_roll == pytest.approx(measured_roll, abs=1e-6)  # and its roll is the one the program read
    session.program.servo_cp(tip + [0.0, 0.001, 0.0], quaternion_xyzw(rotation))
    np.testing.assert_allclose(
        session.teleop_reference.target - held, [0.0, 0.001, 0.0], atol=1e-15
    )  # moves by its difference
    assert abs(session.program.roll_offset) <= turn
    session.release_control(grant.lease)
    assert not session.program.frame_offset.any() and session.program.roll_offset == 0.0  # the surgeon's own frame
    far = session.take_control("API client far", "api")
    start = session.teleop_reference.target.copy()
    session.program.servo_cp(start + [0.0, 0.0, 2 * reach])  # a first setpoint beyond reach is taken as it is
    np.testing.assert_allclose(session.teleop_reference.target, start + [0.0, 0.0, 2 * reach], atol=1e-15)
    session.release_control(far.lease)


def test_the_cameras_grant_and_joint_commands_are_in_the_arms_own_frame_and_leave_the_registration_alone():
    session = PatientSession()
    session.advance(500)
    grant = session.take_control("API client holder", "api")
    session.advance(20)
    held = session.teleop_reference.target.copy()
    # the autocamera moves first (the engine's camera grant sends anchored=False): taken as it is
    session.program.servo_cp(held + [0.0, 1e-4, 0.0], anchored=False)
    np.testing.assert_array_equal(session.teleop_reference.target, held + [0.0, 1e-4, 0.0])
    assert not session.program.frame_offset.any()  # not the holder's registration
    session.advance(200)
    moved = session.teleop_reference.target.copy()
    tip, rotation = measured_pose(session)
    session.program.servo_cp(tip, quaternion_xyzw(rotation))  # the holder's first: registered now
    np.testing.assert_array_equal(session.teleop_reference.target, moved)
    offset = session.program.frame_offset.copy()
    assert offset.any()
    session.program.servo_cp(moved + [0.0, 0.0, 1e-3], anchored=False)  # the camera again: its own frame still
    np.testing.assert_array_equal(session.teleop_reference.target, moved + [0.0, 0.0, 1e-3])
    q = session.teleop_reference.current.q.copy()
    expected, _, _, _ = session.kinematics.tip_frame(q)
    session.program.servo_jp(q)  # joints are the arm's own: the pose they give, unshifted
    np.testing.assert_allclose(session.teleop_reference.target, expected, atol=1e-12)
    np.testing.assert_array_equal(session.program.frame_offset, offset)  # and the registration stays
    session.release_control(grant.lease)
