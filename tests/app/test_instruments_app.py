"""The instruments in the app: the holder drags them, a watcher cannot, the camera's mode and its measures.

In-process (a :class:`PatientSession` the test steps), with the stand-in pages of tests/app/test_app.py.
"""

import numpy as np
import pytest
import viser
from test_app import HOLDER, WATCHER, connect_pages, drag, fire, take

from telemanip.engine.patient_session import PatientSession
from telemanip_app.telemanip_app import TelemanipApp


@pytest.fixture
def app():
    application = TelemanipApp(session=PatientSession(), port=0)
    own_scenes = connect_pages(application)
    take(application, HOLDER)
    application.session.advance(5)
    application.draw()
    yield application
    application.server.stop()
    for own in own_scenes:
        own.stop()


def drag_instrument(app, name, offset, client_id, steps=10):
    drag(app, offset, client_id, steps, handle=app.instruments.handles[name])


def test_the_holder_drags_an_instrument_and_it_is_drawn_where_it_went(app):
    session = app.session
    arm = session.instruments["PSM1"]
    before = arm.tip.copy()
    offset_world = np.array([0.0, 0.01, 0.0])
    drag_instrument(app, "PSM1", offset_world, HOLDER)
    session.advance(300)
    app.draw()
    expected = before + session.trocar.pose[:3, :3].T @ offset_world
    assert np.linalg.norm(arm.tip - expected) < 1e-6
    frame = app.instruments.frames["PSM1"]
    assert np.allclose(frame.position, session.trocar.to_world(arm.tip), atol=1e-9)
    assert np.allclose(app.instruments.handles["PSM1"].position, frame.position)  # the ball back on the tip


def test_a_watchers_drag_moves_no_instrument_and_is_told(app):
    session = app.session
    target = session.instruments["PSM2"].target.copy()
    drag_instrument(app, "PSM2", [0.0, 0.02, 0.0], WATCHER)
    assert np.array_equal(session.instruments["PSM2"].target, target)
    assert any("Not in control" in title for title, _ in app.pages[WATCHER].notifications)
    assert np.allclose(app.instruments.handles["PSM2"].position, session.trocar.to_world(target))  # snapped back


def test_a_port_limit_shows_in_the_status(app):
    session = app.session
    arm = session.instruments["PSM1"]
    far = session.trocar.to_world(arm.port.pivot + 0.5 * arm.port.axis)
    drag_instrument(app, "PSM1", far - np.array(app.instruments.handles["PSM1"].position), HOLDER)
    app.draw()
    assert "PSM1 insertion" in app.status.content


def test_the_camera_mode_goes_auto_and_the_task_tab_measures_it(app):
    session = app.session
    fire(app.panels[HOLDER].inputs["camera_mode"], "auto", HOLDER)
    assert session.camera.mode == "auto"
    for name in ("PSM1", "PSM2"):
        session.set_instrument_target(name, session.instruments[name].tip + [-0.02, -0.02, 0.0])
    for _ in range(60):  # 3 s, drawn at the display's rate
        session.advance(50)
        app.draw()
    assert "camera on auto" in app.status.content
    text = app.panels[WATCHER].follow_text.content
    assert "Camera on auto" in text and "both tools in view" in text
    assert app.follow.metrics.score().camera_moves >= 1
    assert app.panels[WATCHER].inputs["camera_mode"].value == "auto"  # every page shows it
    fire(app.panels[WATCHER].inputs["camera_mode"], "manual", WATCHER)  # a watcher's choice is refused
    assert session.camera.mode == "auto"
    app.on_release(app.panels[HOLDER], viser.GuiEvent(client=None, client_id=HOLDER, target=None))
    session.advance(5)
    app.draw()
    assert session.camera.mode == "manual" and app.values["camera_mode"] == "manual"
