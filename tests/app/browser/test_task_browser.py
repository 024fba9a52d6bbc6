"""The camera task on the real page (Debian chromium via Playwright, 1280 x 800): its labels, its button, trainer
mode, the pointer to a target off the picture and the inset that keeps clear of the targets.

Under CI=true a missing browser fails these tests instead of skipping them. Clicks and moves are the
real mouse's (``page.mouse``, ``locator.click``).
"""

import io
import re
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.browser

from browser_support import ARTIFACTS, SHOWS_WITHIN_MS, click, take, wait_until  # noqa: E402

from telemanip_app.room_miniature import card_covers  # noqa: E402
from telemanip_app.scene import HANDLE_RADIUS  # noqa: E402
from telemanip_app.scope_targets import ARROW_LENGTH, POINTER_RADIUS, picture_points, pointer_angle  # noqa: E402
from telemanip_app.trainer_mode import LABEL as TRAINER_LABEL  # noqa: E402

REPO = Path(__file__).resolve().parents[3]

#: A label's box on the page [CSS px]: viser draws a screen-space label with a 12 px em
#: (SCREEN_EM_CSS_PX in its LabelRenderer.tsx) and pads the text by a fifth of a line; measured on
#: this page at 1280 x 800, "master handle: drag an arrow" spans 157 px (5.6 px a character) and a
#: digit's box 10 x 15 px. Taken generously: 7 px a character, 4 px of padding, 18 px high.
CHAR_PX, PAD_PX, LABEL_HEIGHT_PX = 7.0, 4.0, 18.0

#: Clear space a person needs between two labels to read them apart [px] (a fifth of the em).
LABEL_GAP_PX = 2.5


def _start_task(page):
    """Press the task button (*Start task* on the app's first start, *Restart task* after)."""
    button = page.get_by_role("button", name=re.compile(r"^(Start|Restart) task$")).first
    button.wait_for(state="visible", timeout=SHOWS_WITHIN_MS)
    button.click(force=True, timeout=SHOWS_WITHIN_MS)
    page.get_by_text("Target 1", exact=False).first.wait_for(timeout=SHOWS_WITHIN_MS)


def _client(app, page_count):
    """The viser client of the newest page once the app has seen ``page_count`` pages."""
    assert wait_until(lambda: len(app.server.get_clients()) >= page_count)
    return max(app.server.get_clients().items())[1]


def _project(camera, canvas, points):
    """Page pixels (x right, y down, from the canvas's corner) of world points, by the page's own camera."""
    position, look_at = np.asarray(camera.position, float), np.asarray(camera.look_at, float)
    forward = (look_at - position) / np.linalg.norm(look_at - position)
    right = np.cross(forward, np.asarray(camera.up_direction, float))
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    local = (np.atleast_2d(points) - position) @ np.column_stack([right, up, forward])
    pixels = 0.5 * canvas["height"] / np.tan(0.5 * camera.fov)  # per unit of x/z
    x = 0.5 * canvas["width"] + pixels * local[:, 0] / local[:, 2]
    y = 0.5 * canvas["height"] - pixels * local[:, 1] / local[:, 2]
    return np.column_stack([x, y]), pixels / local[:, 2]


def _label_box(anchor_px, text, anchor):
    """(left, top, right, bottom) [px] of a label of ``text`` anchored at ``anchor_px`` ("top-left" or "top-center")."""
    width = CHAR_PX * len(text) + PAD_PX
    left = anchor_px[0] - (0.5 * width if anchor == "top-center" else 0.0)
    return np.array([left, anchor_px[1], left + width, anchor_px[1] + LABEL_HEIGHT_PX])


def _gap(a, b):
    """Clear distance between two boxes [px] (negative: they overlap)."""
    return max(b[0] - a[2], a[0] - b[2], b[1] - a[3], a[1] - b[3])


def _canvas_pixels(page):
    """The canvas's pixels left of the control panel, and the canvas's box on the page."""
    from PIL import Image

    box = page.locator("canvas").first.bounding_box()
    shot = page.screenshot(clip=box, timeout=SHOWS_WITHIN_MS)
    pixels = np.asarray(Image.open(io.BytesIO(shot)).convert("RGB"), float)
    return pixels, box


def test_at_load_the_target_numbers_stand_apart_and_clear_of_the_master_handle(pages, app):
    """At the page's default camera, no target's number overlaps another's, the orange ball or its label."""
    page = pages.open()
    camera = _client(app, 1).camera
    assert wait_until(lambda: camera.fov is not None)
    canvas = page.locator("canvas").first.bounding_box()
    page.wait_for_timeout(3000)  # the picture only: the check below is the page's camera's geometry
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "task_room_labels.png"))
    labels = app.anatomy.target_labels
    anchors, _ = _project(camera, canvas, labels.anchors)
    boxes = [_label_box(a, label.text, "top-center") for a, label in zip(anchors, labels.labels, strict=True)]
    handle = np.asarray(app.scene.handle.position, float)
    (ball, master), scale = _project(camera, canvas, [handle, handle + app.scene.name_label.position])
    ball_radius = HANDLE_RADIUS * scale[0]
    master_box = _label_box(master, app.scene.name_label.text, "top-left")
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            assert _gap(boxes[i], boxes[j]) >= LABEL_GAP_PX, (i + 1, j + 1, boxes[i], boxes[j])
        assert _gap(boxes[i], master_box) >= LABEL_GAP_PX, (i + 1, boxes[i], master_box)
        # the ball's disc against the box: the box's nearest point to the ball's centre
        nearest = np.clip(ball, boxes[i][:2], boxes[i][2:])
        assert np.linalg.norm(nearest - ball) >= ball_radius + LABEL_GAP_PX, (i + 1, boxes[i], ball, ball_radius)
    # the numbers are on the page, not off its edge
    assert all(0 <= b[0] and b[2] <= canvas["width"] and 0 <= b[1] and b[3] <= canvas["height"] for b in boxes)


def test_a_page_that_opens_after_the_start_shows_the_same_task_button_as_the_holder(pages, app):
    holder = pages.open()
    take(holder, app)
    click(holder, "tab", "Task")
    _start_task(holder)
    holder.get_by_role("button", name="Restart task").wait_for(timeout=SHOWS_WITHIN_MS)
    watcher = pages.open()  # connects while the task runs
    click(watcher, "tab", "Task")
    watcher.get_by_text("Target 1", exact=False).first.wait_for(timeout=SHOWS_WITHIN_MS)
    watcher.get_by_role("button", name="Restart task").wait_for(timeout=SHOWS_WITHIN_MS)
    assert watcher.get_by_role("button", name="Start task", exact=True).count() == 0


def _scope_view(page, app):
    """Take control, tick Endoscope view, and wait until the page has the scope's overlay."""
    click(page, "tab", "View")
    click(page, "checkbox", "Endoscope view")
    assert wait_until(lambda: app.values["camera_frame"] and app.scope_views.overlays)


def _camera_pose(app):
    """The scope camera's world pose now (0 deg optics)."""
    return app.anatomy.camera_pose(app.session.nominal.frame_pose(app.session.latest.snapshot.q, "tip"), 0.0)


def _where(app, canvas, target_index):
    """Page pixel (x, y) where the scope's camera model puts a target now, and its (x right, y down) in half heights."""
    seen = picture_points(_camera_pose(app), app.task.progress().positions[target_index], app.anatomy.field_of_view_deg)
    xy = seen.xy[0]
    h = canvas["height"]
    centre = np.array([canvas["x"] + 0.5 * canvas["width"], canvas["y"] + 0.5 * h])
    return centre + 0.5 * h * xy, xy


def _at_rest(app):
    return np.abs(app.session.latest.snapshot.qd).max() < 5e-3  # [rad/s]


def _click_target(page, app, target_index):
    """A real click on a target in the picture, where the scope's camera model shows it."""
    canvas = page.locator("canvas").first.bounding_box()
    at, xy = _where(app, canvas, target_index)
    assert np.hypot(*xy) < 0.9, xy  # in the picture
    page.mouse.move(*at)
    page.mouse.click(*at)


def test_trainer_mode_refuses_a_click_in_the_picture_and_an_assisted_click_is_scored_as_such(pages, app):
    page = pages.open()
    take(page, app)
    click(page, "tab", "Task")
    click(page, "checkbox", TRAINER_LABEL)
    assert wait_until(lambda: app.values["trainer"])
    _start_task(page)
    _scope_view(page, app)
    assert wait_until(lambda: _at_rest(app), 30.0)  # at rest when asked, every run seen (a re-aim: 2 s)
    handle = np.array(app.scene.handle.position, float)
    _click_target(page, app, 0)
    # refused with the reason on the page's note line; the refusal returns before anything moves
    page.get_by_text("a click does not aim the scope", exact=False).first.wait_for(timeout=SHOWS_WITHIN_MS)
    np.testing.assert_array_equal(np.array(app.scene.handle.position, float), handle)
    assert app.task.task.assisted_moves == 0
    # trainer mode off: the same click aims, and the task's line says it was assisted
    click(page, "tab", "Task")
    click(page, "checkbox", TRAINER_LABEL)
    assert wait_until(lambda: not app.values["trainer"])
    _click_target(page, app, 0)
    page.get_by_text("Centring the clicked point", exact=False).first.wait_for(timeout=SHOWS_WITHIN_MS)
    assert app.task.task.assisted_moves == 1
    page.get_by_text("assisted: 1 click aimed the scope", exact=False).first.wait_for(timeout=SHOWS_WITHIN_MS)


def test_an_arrow_points_to_a_target_off_the_picture_and_the_inset_leaves_a_done_target_in_sight(pages, app):
    """Targets 1 and 2 done by clicks: target 3 is off the picture, done target 1 where the inset used to be."""
    page = pages.open()
    take(page, app)
    click(page, "tab", "Task")
    _start_task(page)
    _scope_view(page, app)
    task = app.task.task
    for k in (0, 1):
        assert wait_until(lambda: _at_rest(app), 30.0)  # at rest when asked, every run seen (a re-aim: 2 s)
        _click_target(page, app, k)
        assert wait_until(lambda k=k: task.current > k)  # centred at 40-60 mm and held 1 s
    assert wait_until(lambda: _at_rest(app), 30.0)  # at rest when asked, every run seen (a re-aim: 2 s)
    pose = _camera_pose(app)
    positions, fov = app.task.progress().positions, app.anatomy.field_of_view_deg
    # the camera model: target 3 is off the picture (its way: the arrow's angle), and done target 1
    # lies where the inset's card sat in the lower left corner
    angle = pointer_angle(pose, positions[2], fov)
    assert angle is not None
    one = picture_points(pose, positions[0], fov)
    assert one.shown[0] and card_covers("lower left", one.xy, one.radius)[0], one

    def looks(pixels, canvas):
        """The arrow's cyan pixels near where it belongs, and done target 1's grey ones at its place."""
        h, centre = canvas["height"], np.array([0.5 * canvas["width"], 0.5 * canvas["height"]])
        rows, cols = np.mgrid[: pixels.shape[0], : pixels.shape[1]]
        arrow_at = centre + (POINTER_RADIUS - 0.5 * ARROW_LENGTH) * 0.5 * h * np.array([np.cos(angle), np.sin(angle)])
        near_arrow = np.hypot(cols - arrow_at[0], rows - arrow_at[1]) < 0.5 * ARROW_LENGTH * 0.5 * h
        cyan = (pixels[..., 2] > pixels[..., 0] + 60) & (pixels[..., 1] > 100)
        sphere_at = centre + one.xy[0] * 0.5 * h
        sphere_px = (one.radius[0] - 0.05) * 0.5 * h  # the sphere's drawn radius, without its label's room
        # the sphere's upper left half: its number's label hangs from its centre to the lower right
        on_sphere = (np.hypot(cols - sphere_at[0], rows - sphere_at[1]) < 0.7 * sphere_px) & (
            (cols - sphere_at[0]) + (rows - sphere_at[1]) < 0
        )
        grey = (np.abs(pixels[..., 0] - pixels[..., 2]) < 20) & (pixels[..., 0] > 70)  # not tissue, not the card
        return int((cyan & near_arrow).sum()), float(grey[on_sphere].mean()), int(on_sphere.sum())

    # the page draws the new picture once it has handled the messages (seconds at 1-3 frames/s): look until it does
    deadline = time.monotonic() + SHOWS_WITHIN_MS / 1000
    while True:
        pixels, canvas = _canvas_pixels(page)
        arrow_pixels, grey_share, sphere_pixels = looks(pixels, canvas)
        if (arrow_pixels > 20 and grey_share > 0.5) or time.monotonic() > deadline:
            break
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "task_pointer.png"))  # committed as docs/patient/task_pointer.png
    # (a page slower than 60 s would see the task time out, idle, and the arrow go: said here if so)
    state = (task.timed_out, app.task.progress().key)
    assert arrow_pixels > 20, (arrow_pixels, angle, state)  # hundreds at 1/4 resolution
    assert sphere_pixels > 20 and grey_share > 0.5, (grey_share, sphere_pixels, state)
