"""A live session's log: the master input, the fixture's event and a law switch, read back."""

import numpy as np

from telemanip.loop.session_log import read_session_log
from telemanip.studies.replay import replay
from telemanip.teleop.patient import attach_patient, default_patient
from telemanip.teleop.session import TeleopSession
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
    assert comparison.source == "master topic" and comparison.samples == 200
    assert np.isfinite(comparison.joint_difference_max_rad)
