"""The instrument task through the live pipeline, and the camera's modes: auto follows, the surgeon wins."""

import numpy as np
import pytest

from telemanip.engine.camera_modes import SURGEON_OVERRIDE_S
from telemanip.engine.fixture import DEFAULT_MARGIN
from telemanip.engine.patient import default_patient
from telemanip.engine.patient_session import PatientSession
from telemanip.errors import ConfigurationError
from telemanip.model.distance_grid import GRID_ERROR
from telemanip.tasks.bimanual_path import BimanualPath, bimanual_task_csv
from telemanip.tasks.instrument_task import score_instruments


@pytest.fixture(scope="module")
def patient():
    return default_patient()


@pytest.fixture(scope="module")
def short_path(patient):
    return BimanualPath.from_text(bimanual_task_csv(11, patient, sites=2), "seed 11, two sites")


@pytest.fixture(scope="module")
def scores(short_path, patient):
    return {camera: score_instruments(short_path, camera, patient=patient) for camera in ("auto", "manual")}


def test_the_autocamera_keeps_both_tools_in_view_through_the_trocar(scores):
    auto = scores["auto"]
    assert auto.camera == "auto"
    assert auto.follow.tools_in_view_fraction >= 0.95  # the bar
    assert auto.max_rcm_error_mm < 0.5
    assert auto.min_instrument_clearance_mm >= 1e3 * (DEFAULT_MARGIN - GRID_ERROR)
    assert auto.camera_refusals == 0
    assert auto.follow.camera_moves >= 1 and auto.follow.camera_path_mm > 5.0  # it did move
    assert auto.follow.horizon_tilt_deg_max < 5.0  # it levels the picture


def test_a_still_scope_shows_less_and_moves_not(scores):
    still, auto = scores["manual"], scores["auto"]
    assert still.camera == "still"
    assert still.follow.camera_moves == 0 and still.follow.camera_path_mm == 0.0
    assert still.follow.midpoint_centred_fraction < auto.follow.midpoint_centred_fraction


def test_bad_choices_are_refused(short_path):
    with pytest.raises(ConfigurationError, match="unknown camera 'zoom'"):
        score_instruments(short_path, "zoom")
    with pytest.raises(ConfigurationError, match="a scope path drives the scope"):
        score_instruments(short_path, "auto", scope_path="camera_task.csv")


@pytest.fixture
def session(patient):
    session = PatientSession(patient=patient)
    yield session
    session.stop()


def test_the_surgeons_input_suspends_the_autocamera_and_releasing_control_ends_it(session):
    grant = session.take_control("page client 1", "page")
    session.set_camera_mode("auto")
    assert session.latest.camera_mode == "manual"  # published by the next step
    session.advance(10)
    assert session.latest.camera_mode == "auto"
    for name, shift in (("PSM1", [-0.03, -0.02, 0.0]), ("PSM2", [-0.03, -0.02, 0.0])):
        session.set_instrument_target(name, session.instruments[name].tip + shift)
    session.advance(1500)
    moved = session.teleop_reference.target.copy()
    assert np.linalg.norm(moved - session.program.home_tip) > 0.005  # the camera followed the tools
    # the surgeon moves the scope: for the override time, only their handle moves it
    handle = session.handle_position.copy()
    session.move_handle(handle)  # one step of a drag, as a page sends it
    session.end_drag()
    after_surgeon = session.teleop_reference.target.copy()
    assert np.linalg.norm(after_surgeon - moved) < 1e-9  # re-anchored where the camera went: no jump
    session.set_instrument_target("PSM1", session.instruments["PSM1"].tip + [0.02, 0.03, 0.0])
    session.advance(int(0.8 * SURGEON_OVERRIDE_S / session.dt))
    assert np.array_equal(session.teleop_reference.target, after_surgeon)
    session.advance(int(1.5 * SURGEON_OVERRIDE_S / session.dt))
    assert not np.array_equal(session.teleop_reference.target, after_surgeon)  # it follows again after
    session.release_control(grant.lease)
    assert session.camera.mode == "manual"
    assert any("control was given back" in event.message for event in session.safety.logged_events()[1])


def test_auto_is_refused_for_angled_optics_and_unknown_modes(session):
    session.set_camera_frame(30.0)
    with pytest.raises(ConfigurationError, match="0 deg optics; the scope has 30 deg"):
        session.set_camera_mode("auto")
    with pytest.raises(ConfigurationError, match="unknown camera mode 'follow'"):
        session.set_camera_mode("follow")
    with pytest.raises(ConfigurationError, match="no instrument 'PSM3'"):
        session.set_instrument_target("PSM3", [0.0, 0.0, 0.1])


def test_a_held_drag_keeps_the_autocamera_suspended_and_a_fault_turns_it_off(session):
    session.take_control("page client 1", "page")
    session.set_camera_mode("auto")
    session.advance(10)
    session.move_handle(session.handle_position.copy())  # a drag begins; a slow page's next input is seconds away
    for name in ("PSM1", "PSM2"):
        session.set_instrument_target(name, session.instruments[name].tip + [-0.03, -0.02, 0.0])
    held = session.teleop_reference.target.copy()
    session.advance(int(2.5 * SURGEON_OVERRIDE_S / session.dt))  # longer than the override, the drag still held
    assert np.array_equal(session.teleop_reference.target, held)
    session.end_drag()
    session.safety.trip("tracking_fault", "a test's fault")  # what a tracking fault does
    session.advance(20)
    assert session.camera.mode == "manual"
    assert any("a fault held the arm" in event.message for event in session.safety.logged_events()[1])
