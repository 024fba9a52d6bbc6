"""The endoscope view in a real browser: not a flat image, and the task's targets show in it.

A viser server with the arm and the anatomy view (the pieces the app's display loop will
drive), one headless chromium page; its camera is put through the scope at the home pose,
where target 1 lies straight ahead at 57 mm. Prints the frame rate of the room view and of
the endoscope view (a figure, not an assertion).
"""

import io
import os

import numpy as np
import pytest

try:
    import playwright.sync_api as playwright_api
except ImportError:
    if os.environ.get("CI", "").lower() == "true":
        raise
    pytest.skip("playwright is not installed (pip install -e '.[test]')", allow_module_level=True)

from browser_support import ARTIFACTS, launch_chromium  # noqa: E402
from waiting import wait_until  # noqa: E402

FRAME_COUNTER = """
async (ms) => {
  let frames = 0;
  const start = performance.now();
  await new Promise((resolve) => {
    const tick = () => { frames++; if (performance.now() - start < ms) requestAnimationFrame(tick); else resolve(); };
    requestAnimationFrame(tick);
  });
  return frames / ((performance.now() - start) / 1000);
}
"""


@pytest.fixture(scope="module")
def scene():
    import viser

    from app.anatomy_view import AnatomyView
    from app.scene import ArmScene
    from telemanip.model import TrocarKinematics, default_trocar, puma560
    from telemanip.teleop import default_patient

    robot = puma560()
    trocar = default_trocar()
    q = TrocarKinematics(robot, trocar).home()
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    arm = ArmScene(server, robot, trocar, trocar.to_world(trocar.home_target))
    arm.set_robot(q)
    view = AnatomyView(server, default_patient(), trocar, robot.tool.field_of_view_deg)
    view.show_progress(0)
    tip_pose = robot.frame_pose(q, "tip")
    view.follow_scope(tip_pose)
    yield server, view, tip_pose
    server.stop()


def _canvas(page):
    """The canvas screenshot and its pixels left of the control panel (which covers the right third)."""
    from PIL import Image

    shot = page.locator("canvas").first.screenshot(timeout=90_000)  # a software-rendered frame can take seconds
    pixels = np.asarray(Image.open(io.BytesIO(shot)).convert("RGB"), float)
    return shot, pixels[:, : int(0.64 * pixels.shape[1])]


def test_endoscope_view_shows_tissue_and_the_targets(scene):
    server, view, tip_pose = scene
    with playwright_api.sync_playwright() as playwright:
        browser = launch_chromium(playwright)
        page = browser.new_page(viewport={"width": 960, "height": 540})
        page.goto(f"http://127.0.0.1:{server.get_port()}")
        assert wait_until(lambda: len(server.get_clients()) == 1, timeout=60.0)
        client = next(iter(server.get_clients().values()))
        trocar = view.trocar.origin
        client.camera.position = (trocar[0] - 0.9, trocar[1] - 1.1, trocar[2] + 0.7)
        client.camera.look_at = tuple(trocar)
        page.wait_for_timeout(4000)
        room_position = np.array(client.camera.position, float)
        room_fps = page.evaluate(FRAME_COUNTER, 3000)
        room_shot, room = _canvas(page)
        ARTIFACTS.mkdir(exist_ok=True)
        (ARTIFACTS / "room_view.png").write_bytes(room_shot)

        view.look_through_scope(client, tip_pose, 0.0)
        page.wait_for_timeout(4000)
        scope_fps = page.evaluate(FRAME_COUNTER, 3000)
        shot, pixels = _canvas(page)
        (ARTIFACTS / "endoscope_view.png").write_bytes(shot)
        view.leave_scope(client)
        assert wait_until(lambda: np.allclose(client.camera.position, room_position, atol=1e-3), timeout=10.0)
        browser.close()
    print(f"\nframes rendered: room view {room_fps:.1f} /s, endoscope view {scope_fps:.1f} /s (960 x 540, SwiftShader)")
    # not a flat image: strong variation and many shades of tissue
    assert pixels.std() > 15.0
    assert len(np.unique(pixels.reshape(-1, 3) // 16, axis=0)) > 40
    # reds dominate inside the patient (tissue), unlike the grey room
    red = (pixels[..., 0] > pixels[..., 2] + 25).mean()
    assert red > 0.5 and red > 2 * (room[..., 0] > room[..., 2] + 25).mean()
    # the current target (cyan, blue above red: no tissue colour is) lies in the middle of the picture
    cyan = (pixels[..., 2] > pixels[..., 0] + 60) & (pixels[..., 1] > 100)
    assert cyan.sum() > 20
    rows, cols = np.nonzero(cyan)
    h, w = cyan.shape[0], cyan.shape[1] / 0.64  # the full canvas's size
    assert abs(rows.mean() - h / 2) < 0.1 * h and abs(cols.mean() - w / 2) < 0.1 * w
    # a pending target (yellow) shows too
    yellow = (pixels[..., 0] > 150) & (pixels[..., 1] > 120) & (pixels[..., 2] < 0.5 * pixels[..., 1])
    assert yellow.sum() > 5
