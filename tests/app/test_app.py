"""The app through its own Python objects: GUI callbacks fired as a given client, the session stepped here."""

import numpy as np
import pytest
import viser

from app.scene import shaft_color
from app.telemanip_app import TelemanipApp
from telemanip.teleop.session import TeleopSession

HOLDER, WATCHER = 11, 22


@pytest.fixture
def app():
    application = TelemanipApp(session=TeleopSession(), port=0)
    application.lock.take(HOLDER)
    yield application
    application.server.stop()


def fire(handle, value, client_id):
    """What a browser does: set the widget's value and run its callbacks as ``client_id``."""
    handle._impl.value = type(handle._impl.value)(value) if not handle._impl.is_button else value
    for callback in list(handle._impl.update_cb):
        callback(viser.GuiEvent(client=None, client_id=client_id, target=handle))


def drag(app, offset, client_id, steps=10):
    handle = app.scene.handle
    start = np.array(handle.position, float)
    for phase, i in [("start", 0)] + [("update", i) for i in range(1, steps + 1)] + [("end", steps)]:
        handle._impl.position = start + np.asarray(offset) * i / steps
        for callback in list(handle._impl_aux.update_cb):
            callback(viser.TransformControlsEvent(client=None, client_id=client_id, target=handle, phase=phase))
        app.session.advance(10)


def test_the_dropdown_switches_the_law_and_rebuilds_the_gain_sliders(app):
    fire(app.controller_dropdown, "slotine_li", HOLDER)
    app.session.advance(2)
    assert app.session.controller.name == "slotine_li"
    assert set(app.gain_sliders) == {"lambda", "K_D", "gamma_inertial", "gamma_friction"}


def test_a_gain_slider_scales_the_declared_default(app):
    fire(app.gain_sliders["K_D"], 0.5, HOLDER)
    app.session.advance(1)
    default = np.array(app.session.controller.gains_spec[1].default)
    np.testing.assert_allclose(app.session.controller.gains["K_D"], 0.5 * default)


def test_a_watcher_is_refused_and_the_widget_reverts(app):
    fire(app.controller_dropdown, "pd_ctc", WATCHER)
    app.session.advance(2)
    assert app.session.controller.name == "afsmc_ctc"
    assert app.controller_dropdown.value == "afsmc_ctc"
    assert any(e.kind == "refused" and str(WATCHER) in e.message for e in app.session.events)


def test_only_the_holders_drag_moves_the_arm(app):
    tip0 = app.session.latest.snapshot.tip.copy()
    drag(app, [0.05, 0.0, 0.0], WATCHER)
    app.session.advance(500)
    np.testing.assert_allclose(app.session.latest.snapshot.tip, tip0, atol=1e-6)
    np.testing.assert_allclose(app.scene.handle.position, app.session.handle_position)  # snapped back
    drag(app, [0.05, 0.0, 0.0], HOLDER)
    app.session.advance(1500)
    snap = app.session.latest.snapshot
    moved = app.session.trocar.to_world(snap.tip) - app.session.trocar.to_world(tip0)
    np.testing.assert_allclose(moved, [0.01, 0.0, 0.0], atol=3e-4)
    assert snap.rcm_error < 1e-3


def test_clutch_holds_the_tip_and_scale_is_applied(app):
    fire(app.clutch_checkbox, True, HOLDER)
    tip0 = app.session.latest.snapshot.tip.copy()
    drag(app, [0.05, 0.0, 0.0], HOLDER)
    app.session.advance(500)
    np.testing.assert_allclose(app.session.latest.snapshot.tip, tip0, atol=1e-5)
    fire(app.clutch_checkbox, False, HOLDER)
    fire(app.scale_slider, 0.5, HOLDER)
    drag(app, [0.0, 0.02, 0.0], HOLDER)
    app.session.advance(1500)
    moved = app.session.trocar.to_world(app.session.latest.snapshot.tip) - app.session.trocar.to_world(tip0)
    np.testing.assert_allclose(moved, [0.0, 0.01, 0.0], atol=3e-4)


def test_a_fault_drops_to_hold_the_ui_says_why_and_the_button_resumes(app):
    app.session.advance(50)
    app.session.simulation.plant.q = app.session.simulation.plant.q + np.array([0.05, 0, 0, 0, 0, 0])
    app.session.advance(5)
    app.draw(slow=True)
    assert app.fault_button.visible
    assert "FAULT" in app.status.content and "tracking_fault" in app.status.content
    assert "tracking_fault" in app.events_markdown.content
    fire(app.fault_button, True, HOLDER)
    app.session.advance(400)
    app.draw(slow=True)
    assert app.session.latest.fault is None and not app.fault_button.visible


def test_status_shows_the_numbers_with_units(app):
    app.session.advance(100)
    app.draw(slow=True)
    text = app.status.content
    for piece in ("sim time", " s ", "real-time factor", "control rate", "Hz", "late steps", "tip error", "mm", "RCM"):
        assert piece in text


def test_shaft_colour_follows_the_rcm_error():
    assert shaft_color(0.5) != shaft_color(1.5) != shaft_color(2.5)
    assert shaft_color(0.99) == shaft_color(0.0)


def test_endoscope_camera_looks_along_the_shaft(app):
    q = app.session.latest.snapshot.q
    tip = app.session.nominal.frame_pose(q, "tip")
    wxyz, position = app.scene.endoscope_camera(tip, 0.0)
    from pinocchio import Quaternion

    w, x, y, z = wxyz
    rotation = Quaternion(w, x, y, z).toRotationMatrix()
    np.testing.assert_allclose(rotation[:, 2], tip[:3, 2], atol=1e-12)  # the camera's +z is the shaft
    np.testing.assert_allclose(position, tip[:3, 3])
    wxyz30, _ = app.scene.endoscope_camera(tip, 30.0)
    r30 = Quaternion(*wxyz30).toRotationMatrix()
    assert np.degrees(np.arccos(r30[:, 2] @ tip[:3, 2])) == pytest.approx(30.0)
