"""A headless run's log replays to the last bit from what it logged; an app session's is sent elsewhere."""

import pytest

from telemanip.cli import main
from telemanip.engine.patient_session import PatientSession
from telemanip.errors import ConfigurationError
from telemanip.studies.replay import replay, replay_run


def test_a_circle_runs_log_replays_exactly_from_its_configuration(tmp_path):
    """The circle is in the logged configuration: replayed from it, not from the /master samples' spline."""
    log = tmp_path / "circle.mcap"
    assert main(["run", "--duration", "0.5", "--quiet", "--log", str(log), "--radius", "0.015"]) == 0
    comparison = replay(str(log))
    assert comparison.source == "configuration" and comparison.exact and comparison.within_tolerance
    assert comparison.joint_difference_max_rad == 0.0 and comparison.tip_difference_max_mm == 0.0
    assert "tolerance 0: a headless run is deterministic" in comparison.format()


def test_an_app_sessions_log_is_refused_with_where_it_replays():
    session = PatientSession()
    session.advance(50)
    with pytest.raises(ConfigurationError, match="app session's log.*telemanip replay"):
        replay_run(session.session_log())
