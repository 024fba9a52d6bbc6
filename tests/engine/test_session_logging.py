"""A live session's log: the master input, the fixture's event and a law switch, read back."""

import numpy as np
import pytest

from telemanip.engine.patient import attach_patient, default_patient
from telemanip.engine.plant_settings import PlantSettings
from telemanip.engine.session import TeleopSession
from telemanip.engine.session_logging import attach_session_recorder, session_log_bytes
from telemanip.engine.session_replay import replay_session
from telemanip.loop.replay_comparison import SAME_REFERENCE_MM
from telemanip.loop.session_log import read_session_log
from telemanip.sim.trajectory import minimum_jerk
from telemanip.studies.replay import replay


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

    # a live log replays from its logged joint reference, with the law switch redone
    # (how close it comes: tests/engine/test_session_replay.py)
    run = replay_session(log)
    assert run.source == "joint reference" and len(run.t) == 200
    assert run.redone == ("t = 1.500 s: law afsmc_ctc, made within the 10 ms before this logged sample",)


def test_a_live_logs_replay_meets_the_filtered_reference_not_the_master_input():
    """A smooth master move with the tremor filter's 25 Hz "unfiltered" cutoff: the master topic is the
    filter's lag ahead of the desired tip, and the replay drives the desired tip the arm was given."""
    session = TeleopSession(controller="pd_ctc", plant=PlantSettings(uncertainty=0.0, friction=False))
    session.teleop_reference.set_tremor_filter(False)  # its 25 Hz "unfiltered" cutoff stays
    recorder = attach_session_recorder(session)
    home = session.teleop_reference.target.copy()
    move, move_time = np.array([0.01, -0.005, 0.02]), 0.8  # [m], [s]
    for k in range(1000):
        session.teleop_reference.set_target(home + minimum_jerk(min(1e-3 * k / move_time, 1.0))[0] * move)
        session.advance(1)
    log = read_session_log(session_log_bytes(session, recorder))
    run = replay_session(log)
    lag_mm = 1e3 * np.linalg.norm(log.column("/master", "target") - log.column("/tip", "tip_desired"), axis=1)
    desired_mm = 1e3 * np.linalg.norm(run.replay_tip_desired - run.logged_tip_desired, axis=1)
    # replaying /master as a path (what this replay did before) drove a reference up to the lag off
    assert desired_mm.max() <= SAME_REFERENCE_MM < 0.2 < lag_mm.max()
    assert run.comparison().within_tolerance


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

    from telemanip.engine.session_logging import session_record, spooled_session_record
    from telemanip.loop.row_spool import RowSpool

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
