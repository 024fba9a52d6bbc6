"""The real page in a real browser (Debian chromium via Playwright), against the app as `telemanip serve` runs it.

Under CI=true a missing browser fails these tests instead of skipping them.
"""

import io
import os
import time

import numpy as np
import pytest
from waiting import wait_until

try:
    import playwright.sync_api as playwright_api
except ImportError:  # a failure in CI, a skip on a machine without the test extra
    if os.environ.get("CI", "").lower() == "true":
        raise
    pytest.skip("playwright is not installed (pip install -e '.[test]')", allow_module_level=True)

from browser_support import ARTIFACTS, CAPTURE_SOCKETS, launch_chromium, send_drag  # noqa: E402


@pytest.fixture(scope="module")
def app():
    from app.telemanip_app import TelemanipApp
    from telemanip.teleop.engine_process import RemoteSession
    from telemanip.teleop.safety import SafetyLimits

    # the engine in its own process, as in `telemanip serve`. Two software-rendered pages on two
    # cores fire their timers up to 0.5 s late, so the master watchdog (tested headless in
    # test_safety.py) is widened here: these tests are about the page and the control lock.
    application = TelemanipApp(session=RemoteSession(safety_limits=SafetyLimits(watchdog_s=3.0)), port=0)
    application.start()
    yield application
    application.stop()


@pytest.fixture(scope="module")
def browser():
    with playwright_api.sync_playwright() as playwright:
        chromium = launch_chromium(playwright)
        yield chromium
        chromium.close()


def _open(browser, app, viewport=(1280, 800)):
    page = browser.new_page(viewport={"width": viewport[0], "height": viewport[1]})
    page.add_init_script(CAPTURE_SOCKETS)
    page.goto(app.url)
    page.get_by_text("Control is free", exact=False).or_(page.get_by_text("holds control")).first.wait_for(
        timeout=60_000
    )
    return page


def _tip_world(app):
    return app.session.trocar.to_world(app.session.latest.snapshot.tip)


def test_page_renders_the_robot_and_the_panel(browser, app):
    from PIL import Image

    page = _open(browser, app)
    page.get_by_role("button", name="Take control").wait_for()
    page.wait_for_timeout(2000)
    ARTIFACTS.mkdir(exist_ok=True)
    shot = page.locator("canvas").first.screenshot(path=str(ARTIFACTS / "page.png"))
    pixels = np.asarray(Image.open(io.BytesIO(shot)).convert("RGB"), float)
    assert pixels.std() > 20.0  # not a blank canvas
    assert len(np.unique(pixels.reshape(-1, 3) // 16, axis=0)) > 30  # a lit scene, many shades
    for text in ("Law", "Motion scale", "Tremor filter", "Live plots (last 10 s)"):
        assert page.get_by_text(text).first.is_visible()
    page.close()


def test_a_drag_moves_the_tip_through_the_trocar_and_the_dropdown_switches_the_law(browser, app):
    page = _open(browser, app)
    page.get_by_role("button", name="Take control").click()
    assert wait_until(lambda: app.lock.holder is not None)
    tip0 = _tip_world(app)
    handle = np.array(app.scene.handle.position, float)
    send_drag(page, "/master_handle", handle, [0.0, 0.04, 0.0])
    assert wait_until(lambda: np.linalg.norm(_tip_world(app) - tip0 - [0.0, 0.008, 0.0]) < 3e-4), _tip_world(app) - tip0
    time.sleep(0.5)
    assert app.session.latest.snapshot.rcm_error < 1e-3  # m
    page.get_by_role("textbox", name="Law").or_(page.get_by_label("Law")).first.click()
    page.get_by_role("option", name="smc_ctc", exact=True).click()
    assert wait_until(lambda: app.session.latest.snapshot.controller == "smc_ctc")
    page.get_by_role("button", name="Release control").click()
    assert wait_until(lambda: app.lock.holder is None)
    page.close()


def test_two_pages_contend_for_control_and_only_the_holder_moves_the_arm(browser, app):
    # two software-rendered pages share two cores with the server: small windows keep each page's
    # frame time (and so its input cadence) well inside the master watchdog's 0.5 s
    first, second = _open(browser, app, (800, 500)), _open(browser, app, (800, 500))
    first.get_by_role("button", name="Take control").click()
    assert wait_until(lambda: app.lock.holder is not None)
    second.get_by_text("holds control; you are watching").wait_for(timeout=10_000)
    assert not second.get_by_role("button", name="Take control").is_visible()
    time.sleep(0.5)
    tip0 = _tip_world(app)
    handle = np.array(app.session.handle_position, float)
    send_drag(second, "/master_handle", handle, [0.03, 0.0, 0.0])
    time.sleep(1.0)
    assert np.linalg.norm(_tip_world(app) - tip0) < 1e-4  # the watcher's drag did nothing
    send_drag(first, "/master_handle", handle, [0.03, 0.0, 0.0])
    assert wait_until(lambda: np.linalg.norm(_tip_world(app) - tip0 - [0.006, 0.0, 0.0]) < 3e-4), (
        _tip_world(app) - tip0,
        "\n".join(e.format() for e in app.session.events[-8:]),
    )
    first.close()  # the holder leaves: control is free again
    assert wait_until(lambda: app.lock.holder is None)
    second.get_by_role("button", name="Take control").click()
    assert wait_until(lambda: app.lock.holder is not None)
    second.close()
