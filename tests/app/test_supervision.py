"""The engine process killed under a running app: every page is told, control is released, a new engine
starts with the last settings within a few seconds, and nothing raises into viser's callbacks meanwhile."""

import threading
import time

import numpy as np
from test_app import HOLDER, connect_pages, fire, take, type_and_enter
from waiting import wait_until

from telemanip.server.remote_session import RemoteSession
from telemanip_app.telemanip_app import TelemanipApp


def test_a_killed_engine_is_restarted_with_the_last_settings_and_control_must_be_retaken():
    app = TelemanipApp(session=RemoteSession(), port=0)
    # the restart waits for this test's word, so what the pages see while no engine runs is checked
    # whatever the machine's speed (a fast restart would otherwise end that window before a check)
    go_on = threading.Event()
    restart = app.session.restart

    def held_restart() -> None:
        assert go_on.wait(60.0), "the test never let the restart go on"
        restart()

    app.session.restart = held_restart
    own_scenes = connect_pages(app)
    pages = app.pages
    app.start()
    try:
        take(app, HOLDER)
        fire(app.panels[HOLDER].inputs["law"], "smc_ctc", HOLDER)
        type_and_enter(app.panels[HOLDER].number_fields["scale"], "0.5", HOLDER)
        assert wait_until(lambda: app.session.latest.snapshot.controller == "smc_ctc")
        home_tip = app.session.trocar.home_target

        def tip_from_home():  # [m]
            return np.linalg.norm(app.session.latest.snapshot.tip - home_tip)

        # the arm away from home when the engine dies: 20 mm of master at scale 0.5
        app.session.move_handle(app.session.home_handle_position() + np.array([0.02, 0.0, 0.0]))
        assert wait_until(lambda: tip_from_home() > 0.005, 30.0)  # 0.17 s at most in contended runs (tests/waiting.py)
        app.session._process.kill()
        killed = time.monotonic()
        # every page is told, control is released
        # the page notifications of a death: 0.08 s at most in contended runs (tests/waiting.py); 60 s
        assert wait_until(lambda: all(any("stopped" in t for t, _ in p.notifications) for p in pages.values()), 60.0)
        assert app.lock.holder is None
        assert "restarting" in app.panels[HOLDER].control_status.content
        assert wait_until(lambda: "no simulation is running" in app.status.content, 60.0)  # 0.15 s at most
        assert not app.session.alive and "real-time factor" not in app.status.content  # no stale figures
        # a request meanwhile is refused in the page, never raised (fire() would propagate an exception)
        told = pages[HOLDER].notifications
        fire(app.panels[HOLDER].inputs["law"], "pd_ctc", HOLDER)
        fire(app.panels[HOLDER].buttons["reset"], True, HOLDER)
        assert sum(t == "Not in control" and "restarting" in b for t, b in told) == 2, told
        assert app.values["law"] == "smc_ctc" and app.panels[HOLDER].inputs["law"].value == "smc_ctc"
        # and Take control is refused until the engine is back
        take(app, HOLDER)
        assert app.lock.holder is None
        assert ("Not yet", "the simulation engine is restarting") in pages[HOLDER].notifications
        go_on.set()
        # back within a few seconds, with the last settings, the arm at rest at home
        # a new engine process up with the last settings: 2.7-3.4 s in contended runs (tests/waiting.py); 60 s
        assert wait_until(lambda: app.engine_restarts == 1 and app.session.alive, 60.0)
        print(f"engine back {time.monotonic() - killed:.1f} s after the kill")
        state = app.session.latest
        assert state.snapshot.controller == "smc_ctc" and app.session.motion_scale == 0.5
        # at rest at home: a resting arm under smc_ctc on the realistic loop chatters at up to
        # 1.6e-3 rad/s with its tip within 0.12 mm of home (4 s headless, measured); a moving one
        # is far above both
        assert np.abs(state.snapshot.qd).max() < 1e-2, state.snapshot.qd  # [rad/s]
        assert tip_from_home() < 5e-4, tip_from_home()  # [m]
        assert wait_until(lambda: app.session.latest.stats.steps > 300)
        assert app.lock.holder is None  # control must be taken again
        assert all(any("restarted" in t for t, _ in p.notifications) for p in pages.values())
        messages = [e.message for e in app.session.events]
        assert any("SIGKILL" in m and "restart" in m for m in messages), messages[-5:]
        # the page's Events carry on from before the death, and its message line is about the new engine
        # (the display loop redraws the box every third frame: 0.1 s; 30 s as the other waits)
        assert wait_until(
            lambda: "engine restarted" in app.events_html.content and "SIGKILL" in app.events_html.content
        )
        assert "engine restarted" in app.panels[HOLDER].message_text, app.panels[HOLDER].message_text
        take(app, HOLDER)
        assert app.lock.holder == HOLDER
        fire(app.panels[HOLDER].inputs["law"], "pd_ctc", HOLDER)  # the new engine obeys the new holder
        assert wait_until(lambda: app.session.latest.snapshot.controller == "pd_ctc")
    finally:
        app.stop()
        for own in own_scenes:
            own.stop()
