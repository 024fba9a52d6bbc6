"""Replaying an app session's log: the logged reference through the session's own pipeline, and what is redone."""

import numpy as np
import pytest

from telemanip.engine.logged_reference import LoggedReference
from telemanip.engine.patient_session import PatientSession
from telemanip.engine.session_replay import replay_session
from telemanip.errors import ConfigurationError
from telemanip.loop.replay_comparison import SAME_REFERENCE_MM
from telemanip.loop.session_log import read_session_log

PAGE_MS = 16  # a page sends the handle's position about every 16 ms during a drag


def drag(session: PatientSession, seconds: float, rng: np.random.Generator) -> None:
    """Drags as a surgeon's page sends them: towards a new goal every second at 0.15 m/s of hand (30 mm/s of tip)."""
    handle = session.handle_position.copy()
    goal = handle
    for k in range(0, int(round(1e3 * seconds)), PAGE_MS):
        if k % 1000 < PAGE_MS:
            goal = handle + rng.normal(0.0, 0.04, 3)  # [m] of hand: 8 mm of tip at the 0.2 scale
        step = goal - handle
        distance = float(np.linalg.norm(step))
        if distance > 1e-6:
            handle = handle + step * min(1.0, 0.15 * 1e-3 * PAGE_MS / distance)
            session.move_handle(handle)
        session.advance(PAGE_MS)


def check_reproduced(run) -> None:
    """The replay drove the session's reference, and its arm moved as the session's did."""
    comparison = run.comparison()
    # at every logged instant the replay's desired tip is the session's (JSON keeps a float's digits)
    desired = 1e3 * np.linalg.norm(run.replay_tip_desired - run.logged_tip_desired, axis=1)
    assert desired.max() <= SAME_REFERENCE_MM, desired.max()
    assert comparison.within_tolerance, comparison.format()
    # The replay runs the session's law and plant on the session's reference, so its tip error is of
    # the session's size, and two arms each within the session's largest tip error of one desired tip
    # differ by at most twice it. On the realistic loop that error (0.4 mm here) is larger than what
    # the spline between the 10 ms samples changes (0.07-0.14 mm measured), so this holds with room.
    assert comparison.tip_difference_max_mm <= 2.0 * comparison.logged_tip_error_max_mm, comparison.format()


def test_an_app_session_with_the_live_pipeline_on_replays_its_reference():
    """Tremor filter, speed limit, fixture and a scope roll: all upstream of the logged reference."""
    rng = np.random.default_rng(0)
    session = PatientSession()
    drag(session, 1.5, rng)
    session.add_roll(np.radians(15.0))  # the Roll +15 deg button
    drag(session, 1.5, rng)
    log = read_session_log(session.session_log())
    run = replay_session(log)
    assert run.kind == "app session" and not run.not_reproduced
    np.testing.assert_array_equal(run.t, log.times("/joint_states"))  # every logged instant compared
    check_reproduced(run)


def test_resets_and_scenario_starts_are_redone_where_the_session_did_them():
    rng = np.random.default_rng(1)
    session = PatientSession()
    drag(session, 1.0, rng)
    session.reset()  # the arm jumps home, at rest
    session.advance(7)
    drag(session, 0.5, rng)
    session.set_scenario("circle")  # the arm jumps to the circle's first point (20 mm off the axis)
    session.log("info", "scenario", "scenario circle")  # the app logs it (telemanip_app)
    session.advance(1003)
    run = replay_session(read_session_log(session.session_log()))
    assert len(run.redone) == 2, run.redone
    assert "reset to the home pose" in run.redone[0] and "scenario circle" in run.redone[1]
    check_reproduced(run)


def test_a_session_whose_whole_reference_the_log_holds_replays_to_the_last_bit():
    """Law and gain switches, an adaptation reset and a reset, all at logged instants, on a reference the
    log holds exactly (a spline through its own samples): the replay is the session, bit for bit."""
    rng = np.random.default_rng(2)
    first = PatientSession()
    drag(first, 1.5, rng)
    log = read_session_log(first.session_log())
    times = log.times("/joint_states")
    held = LoggedReference(times, log.column("/joint_states", "q_reference"), log.column("/tip", "tip_desired"), 1e-3)
    session = PatientSession()
    session.simulation.reference = held  # what the log will hold between its samples, exactly
    session.advance(500)
    session.set_controller("pd_ctc")
    session.advance(300)
    session.set_gain("Kp", 2500.0)
    session.advance(300)
    session.set_controller("afsmc_ctc")
    session.advance(200)
    session.reset_adaptation()
    session.advance(201)  # to the first log's last sample (1.500 s) and one step on: the reset's segment
    session.reset()  # starts right after it, so the replay's spline before it has the first log's knots
    session.advance(400)
    data = session.session_log()
    run = replay_session(read_session_log(data))
    assert len(run.redone) == 5, run.redone  # pd_ctc, Kp, afsmc_ctc, the adaptation reset, the reset
    assert np.array_equal(run.replay_q, run.logged_q)
    assert np.array_equal(run.replay_tip, run.logged_tip)


def test_a_plant_change_is_named_as_not_reproduced():
    session = PatientSession()
    session.advance(300)
    session.set_plant(seed=5)  # Re-draw the robot
    session.advance(300)
    run = replay_session(read_session_log(session.session_log()))
    (line,) = run.not_reproduced
    assert line.startswith("t = 0.300 s: plant settings: uncertainty 0.2, seed 5,") and "another robot" in line


def test_a_headless_runs_log_is_not_an_app_session(tmp_path):
    from telemanip.cli import main

    log = tmp_path / "run.mcap"
    assert main(["run", "--duration", "0.1", "--quiet", "--log", str(log)]) == 0
    with pytest.raises(ConfigurationError, match="'circle', not an app session's"):
        replay_session(read_session_log(str(log)))
