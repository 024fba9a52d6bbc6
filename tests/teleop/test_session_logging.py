"""A live session's log: the master input, the fixture's event and a law switch, read back."""

import numpy as np
import pytest

from telemanip.loop.session_log import read_session_log
from telemanip.sim.trajectory import minimum_jerk
from telemanip.studies.replay import replay
from telemanip.teleop.patient import attach_patient, default_patient
from telemanip.teleop.session import PlantSettings, TeleopSession
from telemanip.teleop.session_logging import attach_session_recorder, session_log_bytes


def test_live_session_log_has_master_input_events_and_law_switches():
    session = TeleopSession(controller="pd_ctc")
    attach_patient(session, default_patient())
    recorder = attach_session_recorder(session)
    target = session.teleop_reference.target + np.array([0.0, 0.0, 0.06])  # into the bowel
    session.teleop_reference.set_target(target)
    session.advance(1500)
    session.set_controller("afsmc_ctc")
    session.advance(500)
    data = session_log_bytes(session, recorder)
    log = read_session_log(data)
    assert len(log.times("/joint_states")) == 200
    np.testing.assert_array_equal(log.column("/master", "target")[-1], target)
    assert [m["law"] for _, m in log.messages["/controller"]] == ["pd_ctc", "afsmc_ctc"]
    names = [m["name"] for _, m in log.messages["/events"]]
    assert "fixture" in names
    assert log.configuration["scenario"] == "teleoperation"
    assert log.configuration["servo"]["profile"] == "realistic"  # the loop the session ran, for the replay
    # the fixture held the desired tip short of the bowel target, 5 mm from tissue
    assert log.column("/tip", "tip_desired")[-1][2] < target[2] - 0.005

    # a live log replays from its /master topic, as a path through the headless pipeline
    comparison = replay(data)
    # (the live path began with a 60 mm step the master topic starts after, and the fixture held
    # the tip: how close a replay comes is checked below, on a session without either)
    assert comparison.source == "master topic" and comparison.samples == 200
    assert np.isfinite(comparison.joint_difference_max_rad)


def test_a_live_logs_replay_differs_only_by_the_live_filter_and_the_tracking():
    """A smooth master move on the exact, frictionless robot with the tremor filter off and no fixture:
    the replay's tip is within the two runs' tracking errors plus what the live filter did."""
    session = TeleopSession(controller="pd_ctc", plant=PlantSettings(uncertainty=0.0, friction=False))
    session.teleop_reference.set_tremor_filter(False)  # its 25 Hz "unfiltered" cutoff stays
    recorder = attach_session_recorder(session)
    home = session.teleop_reference.target.copy()
    move, move_time = np.array([0.01, -0.005, 0.02]), 0.8  # [m], [s]
    for k in range(1000):
        session.teleop_reference.set_target(home + minimum_jerk(min(1e-3 * k / move_time, 1.0))[0] * move)
        session.advance(1)
    data = session_log_bytes(session, recorder)
    comparison = replay(data)
    assert comparison.source == "master topic" and comparison.samples == 100
    # At each logged instant, by the triangle inequality both ways,
    #   | |tip_replay - tip_live| - |desired_replay - desired_live| | <= e_replay + e_live,
    # e the tip errors (both in the comparison). The replay's desired tip is the spline through
    # the /master samples, which passes through them at these instants (to the CSV's 1e-9 m); the
    # live desired tip is the master through the live filter: |master - desired_live| is in the
    # log. So the largest tip difference is the filter's largest lag to within the tracking.
    log = read_session_log(data)
    np.testing.assert_array_equal(log.times("/master"), log.times("/tip"))
    lag_mm = 1e3 * np.linalg.norm(log.column("/master", "target") - log.column("/tip", "tip_desired"), axis=1)
    tracking_mm = comparison.logged_tip_error_max_mm + comparison.replay_tip_error_max_mm
    assert abs(comparison.tip_difference_max_mm - lag_mm.max()) <= tracking_mm + 1e-5, (comparison, lag_mm.max())
    # on this robot the tracking is a few hundredths of a mm: the bound is the live filter's lag
    assert tracking_mm < 0.2 < lag_mm.max()


def test_a_headless_path_runs_replay_is_exact(tmp_path):
    """``run --log`` attaches the master path; a headless run is deterministic: the replay is the run, bit for bit."""
    from telemanip.cli import main

    path, log = tmp_path / "path.csv", tmp_path / "run.mcap"
    path.write_text("t,x,y,z\n0,0,0,0.1\n0.2,0.004,0,0.1\n0.4,0.004,0.004,0.102\n")
    assert (
        main(["run", "--scenario", "path", "--path", str(path), "--duration", "0.4", "--log", str(log), "--quiet"]) == 0
    )
    comparison = replay(str(log))
    assert comparison.source == "attachment" and comparison.samples == 40
    assert comparison.joint_difference_max_rad == 0.0 and comparison.tip_difference_max_mm == 0.0
    assert comparison.replay_tip_error_max_mm == pytest.approx(comparison.logged_tip_error_max_mm, rel=1e-12)


def test_the_spooled_record_with_its_events_reads_back_as_the_whole_record():
    """What the engine hands the viewer: the record less the rows on the spool's file, the events included."""
    import os

    from telemanip.loop.row_spool import RowSpool
    from telemanip.teleop.session_logging import session_record, spooled_session_record

    session = TeleopSession(controller="pd_ctc")
    recorder = attach_session_recorder(session)
    recorder.spool = RowSpool(recorder.spool.width, block_rows=64)  # small blocks: most rows on the file
    session.advance(1500)
    session.log("warning", "note", "a line of the event log")
    spooled = spooled_session_record(session, recorder)
    assert spooled.rows.rows_on_file == 128 and len(spooled.rows.recent) == 22  # 150 rows
    assert ("note", "a line of the event log") in [(kind, message) for _, _, kind, message in spooled.events]
    reader = os.dup(recorder.spool.fileno())  # another process's descriptor of the same file
    try:
        read = spooled.read(reader)
    finally:
        os.close(reader)
    whole = session_record(session, recorder)
    np.testing.assert_array_equal(read.q, whole.q)
    np.testing.assert_array_equal(read.master, whole.master)
    assert read.events == whole.events and read.controllers == whole.controllers
