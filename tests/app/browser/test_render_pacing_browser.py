"""A page that renders WebGL in software: it draws nothing at rest, and it says how fast it draws (issue 40)."""

import re
import time

from browser_support import SHOWS_WITHIN_MS, wait_until

#: The readout's words (telemanip_app.frame_rate): "2.4 frames/s, 180 ms a frame (software rendering)".
READOUT = re.compile(r"^\d+\.\d frames/s(, \d+ ms a frame)? \(software rendering\)$")


def renders(page) -> int:
    return page.evaluate("() => window.__renders.length")


def test_a_software_page_at_rest_draws_no_frames_and_shows_its_frame_rate_clear_of_the_panel(holder, app):
    page = holder
    # viser's page drew one frame a second at rest (its heartbeat) and a run of frames after every
    # message batch; paced, a page with nothing new draws nothing (3 s without a render, once it settled)
    quiet = []

    def three_quiet_seconds() -> bool:
        before = renders(page)
        time.sleep(3.0)
        quiet.append(renders(page) - before)
        return quiet[-1] == 0

    assert wait_until(three_quiet_seconds, 45.0, 0.0), f"renders in each 3 s at rest: {quiet}"
    readout = page.locator("[data-telemanip-frame-rate]")
    readout.wait_for(state="visible", timeout=SHOWS_WITHIN_MS)
    assert READOUT.match(readout.text_content()), readout.text_content()
    # in the 3D view's corner, not over the docked panel, and the pointer passes through it
    box, canvas = readout.bounding_box(), page.locator("canvas").first.bounding_box()
    assert canvas["x"] <= box["x"] and box["x"] + box["width"] <= canvas["x"] + canvas["width"]
    assert canvas["y"] <= box["y"] and box["y"] + box["height"] <= canvas["y"] + canvas["height"]
    assert readout.evaluate("(e) => getComputedStyle(e).pointerEvents") == "none"
