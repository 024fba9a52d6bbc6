"""Benchmark of the browser app with one real browser connected (issue 4's performance figures).

    python tools/bench_app.py [--seconds 60] [--scope] [--resolution auto|full|1/2|1/4]

Starts the app as `telemanip serve` does (engine in its own process), opens one headless
Debian chromium page, takes control, and drags the master handle in random strokes for
the given time. With ``--scope`` the page looks through the endoscope instead, at the given
picture resolution, and the strokes are real mouse drags on the picture (pan). It prints:

* control loop: steps, late steps (started more than 1 ms after due) and their fraction,
  the start-lag histogram, achieved control rate and real-time factor (from the engine);
* scene updates: frames the server drew and sent per second, and the renders per second the
  page actually drew (counted where three.js starts each one; viser draws on demand, so the
  animation-frame rate is not the picture's);
* drag to motion: per stroke, the wall time from the first handle message reaching the
  server to the first frame sent with the arm moved (median, 95th percentile, max), and the
  page's median frame time, which the browser adds before the pixels change.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from browser_support import CAPTURE_SOCKETS, DRAG_SCRIPT, RENDER_COUNTER, RENDER_SCALE, launch_chromium  # noqa: E402

from telemanip.studies.host_floor import HostFloor, floor_line  # noqa: E402
from telemanip_app.picture_resolution import CHOICES as PICTURE_RESOLUTIONS  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="length of the random drag session [s]")
    parser.add_argument("--scope", action="store_true", help="look through the endoscope and drag the picture")
    parser.add_argument(
        "--resolution", default="auto", choices=PICTURE_RESOLUTIONS, help="the scope picture's (View tab)"
    )
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    from telemanip_app.telemanip_app import TelemanipApp

    app = TelemanipApp(port=0)
    app.start()
    rng = np.random.default_rng(4)
    try:
        with sync_playwright() as playwright:
            browser = launch_chromium(playwright)
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.add_init_script(CAPTURE_SOCKETS)
            page.add_init_script(RENDER_COUNTER)
            page.goto(app.url)
            page.get_by_role("button", name="Take control").click()
            while app.lock.holder is None:
                time.sleep(0.05)
            if args.scope:
                for role, name in (("tab", "View"), ("checkbox", "Endoscope view")):
                    control = page.get_by_role(role, name=name).first  # a software-drawn page may take a while
                    control.wait_for(state="visible", timeout=120_000)
                    control.click(force=True, timeout=120_000)
                while app.values["camera_frame"] is False:
                    time.sleep(0.05)
                if args.resolution != "auto":
                    label = "Picture resolution"
                    page.get_by_role("textbox", name=label).or_(page.get_by_label(label)).first.click(force=True)
                    page.get_by_role("option", name=args.resolution, exact=True).click(force=True)
                time.sleep(8.0)  # the page settles into the picture
                box = page.locator("canvas").first.bounding_box()
                scale = page.evaluate(RENDER_SCALE)
            time.sleep(1.0)
            renders0 = page.evaluate("() => window.__renders.length")
            floor = HostFloor().start()  # the host alone, over the same window (telemanip.studies.host_floor)
            first = app.session.latest.stats
            frames0, t0 = app.frames_drawn, time.perf_counter()
            strokes = 0
            while time.perf_counter() - t0 < args.seconds:
                if args.scope:  # a pan stroke with the real mouse, from near the picture's centre
                    x, y = box["x"] + 0.5 * box["height"] * (1 + rng.uniform(-0.2, 0.2, 2)) * [
                        box["width"] / box["height"],
                        1,
                    ]
                    dx, dy = rng.normal(scale=0.06 * box["height"], size=2)
                    page.mouse.move(x, y)
                    page.mouse.down()
                    page.mouse.move(x + dx, y + dy, steps=15)
                    page.mouse.up()
                else:
                    start = np.array(app.session.handle_position, float)
                    offset = rng.normal(scale=0.02, size=3)
                    home = app.session.home_handle_position()
                    offset = np.clip(start + offset - home, -0.08, 0.08) + home - start
                    page.evaluate(DRAG_SCRIPT, ["/master_handle", start.tolist(), offset.tolist(), 15])
                strokes += 1
                time.sleep(rng.uniform(0.3, 1.0))  # hand still between strokes
            elapsed = time.perf_counter() - t0
            last = app.session.latest.stats
            floor.stop()
            renders = np.array(page.evaluate("() => window.__renders"))[renders0:]
            browser.close()
    finally:
        app.stop()
    steps = last.steps - first.steps
    late = last.late_steps - first.late_steps
    histogram = np.array(last.lag_histogram) - np.array(first.lag_histogram)
    latencies = 1e3 * np.array(app.drag_latency.latencies)
    frame_ms = np.diff(renders)
    view = f"the endoscope view at {scale:.2f} of its pixels" if args.scope else "the room view"
    print(f"benchmark: {elapsed:.0f} s of random drags, {strokes} strokes, one chromium page 1280 x 800, {view}")
    print(f"control loop   {steps} steps, {late} late ({100 * late / steps:.3f} %), max lag {last.max_lag_ms:.1f} ms")
    print(f"               rate {last.control_rate_hz:.1f} Hz, real-time factor {last.real_time_factor:.3f}")
    print(f"               {floor_line(floor.result)}")
    bins = ("<0.1", "<0.25", "<0.5", "<1", "<2", "<5", "<10", ">=10")
    print("               start lag [ms]: " + ", ".join(f"{b}: {n}" for b, n in zip(bins, histogram, strict=True)))
    print(
        "               lag p50/p99/p99.9 [ms] (the engine's, whole run): "
        + "/".join(f"{lag:.2f}" for lag in last.lag_percentiles_ms)
    )
    print(f"scene updates  server drew and sent {(app.frames_drawn - frames0) / elapsed:.1f} frames/s")
    print(
        f"               page rendered {len(renders) / elapsed:.1f} renders/s, "
        f"median interval {np.median(frame_ms):.1f} ms"
    )
    if len(latencies):
        print(
            f"drag->motion   server: median {np.median(latencies):.1f} ms, p95 {np.percentile(latencies, 95):.1f} ms, "
            f"max {latencies.max():.1f} ms over {len(latencies)} strokes; "
            f"+ one page frame ({np.median(frame_ms):.1f} ms) until shown"
        )
    print(f"               scheduling: {[e.message for e in app.session.events if e.kind == 'scheduling']}")


if __name__ == "__main__":
    main()
