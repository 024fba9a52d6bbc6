"""A scope-view session as two people would hold it: does the 1 kHz loop stay on time?

    python tools/bench_scope_session.py [--minutes 10] [--pages 2] [--resolution auto] [--no-download]

Starts the app as ``telemanip serve`` does (the engine in its own process), opens ``--pages``
headless Debian chromium pages at 1280 x 800 in one browser (a holder and watchers), takes
control in the first, turns the endoscope view on in every page, and for ``--minutes`` the
holder drags the picture with the real mouse (pans, and a shift-drag zoom every fourth
stroke) with the hand still 0.5-2 s between strokes. At the end the holder clicks
*Download session log* and the download is timed from the click to the file on the page's
side. Every minute it prints a row; at the end a summary:

* the loop (the engine's own counters): steps, late steps (started more than 1 ms after due)
  and their fraction, control rate (steps over wall time) [Hz], resynchronisations, start-lag
  and step-time percentiles [ms];
* the machine: CPU time stolen by the host (``/proc/stat`` steal) and idle, as % of both
  cores, because on a shared virtual machine a loop late for want of a CPU the host took is
  not a finding about the loop;
* each page's renders per second (counted where three.js clears the canvas), and the CPU the
  engine, the viewer (this process: viser's server and the display loop) and chromium used,
  in cores;
* the download: its time [s] and size [MB = 1e6 bytes], and the loop's late steps while it ran.
"""

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from browser_support import RENDER_COUNTER, launch_chromium  # noqa: E402

from telemanip.studies.host_floor import HostFloor, floor_line  # noqa: E402
from telemanip_app.picture_resolution import CHOICES as PICTURE_RESOLUTIONS  # noqa: E402


def cpu_times() -> np.ndarray:
    """The machine's CPU times since boot (user, nice, system, idle, iowait, irq, softirq, steal) [ticks]."""
    with open("/proc/stat") as stat:
        return np.array([int(v) for v in stat.readline().split()[1:9]], float)


def process_cpu_s(pids: list[int]) -> float:
    """CPU time the processes have used since they started (user + system) [s]."""
    total = 0.0
    for pid in pids:
        try:
            with open(f"/proc/{pid}/stat") as stat:
                fields = stat.read().rsplit(")", 1)[1].split()
        except OSError:
            continue  # gone meanwhile
        total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    return total


def chromium_pids() -> list[int]:
    """The browser's processes (its GPU process draws the pages' WebGL in software)."""
    pids = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/cmdline", "rb") as cmdline:
                    if b"chromium" in cmdline.read().split(b"\0")[0]:
                        pids.append(int(entry))
            except OSError:
                continue
    return pids


def share(before: np.ndarray, after: np.ndarray) -> tuple[float, float]:
    """Steal and idle between two :func:`cpu_times` readings, as % of all the CPUs' time."""
    spent = after - before
    total = spent.sum() or 1.0
    return 100.0 * spent[7] / total, 100.0 * spent[3] / total


def time_the_download_stages(app) -> dict[str, float]:
    """Wrap the app's session-log call and its send, to time each: returns where the times will be [s, perf_counter]."""
    import telemanip_app.tabs.run_tab as app_module  # where the Run tab sends the log from

    stages: dict[str, float] = {}
    session_log, send = app.session.session_log, app_module.send_session_log

    def timed_session_log():
        stages["call"] = time.perf_counter()
        try:
            return session_log()
        finally:
            stages["built"] = time.perf_counter()

    def timed_send(client, data):
        try:
            return send(client, data)
        finally:
            stages["queued"] = time.perf_counter()

    app.session.session_log = timed_session_log
    app_module.send_session_log = timed_send
    return stages


def stage_text(stages: dict[str, float], clicked: float, done: float) -> str:
    """The download's stages [s]: the click to the server's call, the log's build, the send's queueing, the rest."""
    if not {"call", "built", "queued"} <= stages.keys():
        return "stages not timed (" + ", ".join(sorted(stages)) + ")"
    return (
        f"click to the server's call {stages['call'] - clicked:.1f} s, "
        f"the log {stages['built'] - stages['call']:.1f} s, "
        f"queued to the page {stages['queued'] - stages['built']:.1f} s, transfer and the page's save "
        f"{done - stages['queued']:.1f} s"
    )


class Window:
    """The loop's and the machine's figures between two instants."""

    def __init__(self, app) -> None:
        self.app = app
        self.stats = app.session.latest.stats
        self.cpu = cpu_times()
        self.wall = time.perf_counter()
        self.processes = {
            "engine": process_cpu_s([app.session._process.pid]),
            "viewer": process_cpu_s([os.getpid()]),
            "chromium": process_cpu_s(chromium_pids()),
        }

    def row(self, later: "Window") -> dict:
        steps = later.stats.steps - self.stats.steps
        late = later.stats.late_steps - self.stats.late_steps
        steal, idle = share(self.cpu, later.cpu)
        return {
            "wall_s": later.wall - self.wall,
            "steps": steps,
            "late": late,
            "late_pct": 100.0 * late / max(steps, 1),
            "rate_hz": steps / max(later.wall - self.wall, 1e-9),
            "resyncs": later.stats.resyncs - self.stats.resyncs,
            "steal_pct": steal,
            "idle_pct": idle,
            "cores": {
                name: (later.processes[name] - self.processes[name]) / max(later.wall - self.wall, 1e-9)
                for name in self.processes
            },
        }


def open_page(browser, url: str, init_script: str = RENDER_COUNTER, own_context: bool = False):
    """A 1280 x 800 page of the app with ``init_script`` run before the page's own (``own_context``: in a
    browser context of its own, as a second person's browser window), once its panel says who holds control."""
    if own_context:
        page = browser.new_context(viewport={"width": 1280, "height": 800}).new_page()
    else:
        page = browser.new_page(viewport={"width": 1280, "height": 800}, accept_downloads=True)
    page.set_default_timeout(180_000)  # a software-rendered page on two shared cores is slow to come up
    page.add_init_script(init_script)
    page.goto(url)
    page.get_by_text("Control is free", exact=False).or_(page.get_by_text("holds control")).first.wait_for()
    return page


def enter_scope_view(app, pages: list, resolution: str) -> int:
    """The first page takes control, every page ticks *Endoscope view* (at ``resolution`` unless auto);
    returns once the app has every page in the scope view, with the holder's client id."""
    holder = pages[0]
    click(holder, "button", "Take control")
    while app.lock.holder is None:
        time.sleep(0.05)
    for page in pages:
        click(page, "tab", "View")
        click(page, "checkbox", "Endoscope view")
        if resolution != "auto":
            label = "Picture resolution"
            page.get_by_role("textbox", name=label).or_(page.get_by_label(label)).first.click(force=True)
            page.get_by_role("option", name=resolution, exact=True).click(force=True)
    while len([v for v in app.scope_views.optics.values() if v is not None]) < len(pages):
        time.sleep(0.1)
    return app.lock.holder


def click(page, role: str, name: str) -> None:
    control = page.get_by_role(role, name=name).first
    control.wait_for(state="visible")
    control.click(force=True)  # a page drawing a frame a second is never "stable" for Playwright


def stroke(page, box: dict, rng: np.random.Generator, zoom: bool) -> None:
    """One drag on the picture with the real mouse: a pan, or with shift held a zoom (up/down)."""
    x = box["x"] + box["width"] * (0.5 + rng.uniform(-0.15, 0.15))
    y = box["y"] + box["height"] * (0.5 + rng.uniform(-0.15, 0.15))
    dx, dy = (0.0, rng.normal(scale=0.05 * box["height"])) if zoom else rng.normal(scale=0.06 * box["height"], size=2)
    if zoom:
        page.keyboard.down("Shift")
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + dx, y + dy, steps=15)
    page.mouse.up()
    if zoom:
        page.keyboard.up("Shift")


def renders(page) -> int:
    return page.evaluate("() => window.__renders.length")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0, help="length of the session [min] (10)")
    parser.add_argument("--pages", type=int, default=2, help="pages in the scope view: the holder and watchers (2)")
    parser.add_argument("--resolution", default="auto", choices=PICTURE_RESOLUTIONS, help="picture resolution (auto)")
    parser.add_argument("--no-download", action="store_true", help="skip the session log download at the end")
    parser.add_argument("--seed", type=int, default=7, help="seed of the strokes (7)")
    args = parser.parse_args()
    if args.pages < 1:
        parser.error(f"--pages {args.pages}: at least one page is needed")
    from playwright.sync_api import sync_playwright

    from telemanip_app.telemanip_app import TelemanipApp

    app = TelemanipApp(port=0)
    app.start()
    rng = np.random.default_rng(args.seed)
    rows = []
    try:
        with sync_playwright() as playwright:
            browser = launch_chromium(playwright)
            pages = [open_page(browser, app.url) for _ in range(args.pages)]
            holder = pages[0]
            enter_scope_view(app, pages, args.resolution)
            time.sleep(5.0)  # the pages settle into the picture
            box = holder.locator("canvas").first.bounding_box()
            print(
                f"session: {args.minutes:g} min, {args.pages} chromium pages 1280 x 800 in the endoscope view "
                f"(picture resolution {args.resolution}), the holder dragging the picture",
                flush=True,
            )
            print(f"scheduling: {[e.message for e in app.session.events if e.kind == 'scheduling']}", flush=True)
            print(
                f"{'min':>5}{'steps':>8}{'late':>7}{'late %':>8}{'rate Hz':>9}{'resync':>7}"
                f"{'steal %':>8}{'idle %':>7}  cores engine/viewer/chromium  renders/s per page",
                flush=True,
            )
            floor = HostFloor().start()  # the host alone, over the same window (telemanip.studies.host_floor)
            first = Window(app)
            last, last_renders = first, [renders(p) for p in pages]
            strokes = 0
            end = first.wall + 60.0 * args.minutes
            next_row = first.wall + 60.0
            while time.perf_counter() < end:
                stroke(holder, box, rng, zoom=strokes % 4 == 3)
                strokes += 1
                time.sleep(rng.uniform(0.5, 2.0))  # the hand still between strokes
                if time.perf_counter() >= next_row or time.perf_counter() >= end:
                    now = Window(app)
                    counts = [renders(p) for p in pages]
                    row = last.row(now)
                    rates = [(c - c0) / row["wall_s"] for c, c0 in zip(counts, last_renders, strict=True)]
                    rows.append(row)
                    print(
                        f"{(now.wall - first.wall) / 60:5.1f}{row['steps']:8d}{row['late']:7d}{row['late_pct']:8.2f}"
                        f"{row['rate_hz']:9.1f}{row['resyncs']:7d}{row['steal_pct']:8.1f}{row['idle_pct']:7.1f}  "
                        + "{engine:.2f}/{viewer:.2f}/{chromium:.2f}".format(**row["cores"]).ljust(29)
                        + " ".join(f"{r:.1f}" for r in rates),
                        flush=True,
                    )
                    last, last_renders = now, counts
                    next_row += 60.0
            session = first.row(last)
            floor.stop()
            download = None
            if not args.no_download:
                click(holder, "tab", "Run")
                stages = time_the_download_stages(app)
                before = Window(app)
                started = time.perf_counter()
                try:
                    with holder.expect_download(timeout=300_000) as event:
                        click(holder, "button", "Download session log")
                    size = Path(event.value.path()).stat().st_size
                except Exception:
                    # what the server did meanwhile: its stages and last events
                    print(f"download failed; stages timed: {stages}", flush=True)
                    for e in list(app.session.events)[-8:]:
                        print(f"  event {e.kind}: {e.message}", flush=True)
                    holder.screenshot(path="download_failed.png")
                    raise
                done = time.perf_counter()
                took = done - started
                download = (took, size, before.row(Window(app)), stage_text(stages, started, done))
            stats = app.session.latest.stats
            browser.close()
    finally:
        app.stop()
    print(
        f"whole session: {session['wall_s'] / 60:.1f} min, {strokes} strokes; loop {session['steps']} steps, "
        f"{session['late']} late ({session['late_pct']:.3f} %), {session['rate_hz']:.1f} Hz, "
        f"{session['resyncs']} resyncs; host steal {session['steal_pct']:.1f} % of the CPUs, idle "
        f"{session['idle_pct']:.1f} %; cores used: "
        + ", ".join(f"{name} {cores:.2f}" for name, cores in session["cores"].items())
    )
    print(floor_line(floor.result))
    lag = stats.lag_percentiles_ms
    # a build before the loop timed its steps has no step figures: NaN (the tool also measures older builds)
    step = getattr(stats, "step_percentiles_ms", (float("nan"),) * 3)
    print(
        f"engine since start: start lag p50/p99/p99.9 {lag[0]:.2f}/{lag[1]:.2f}/{lag[2]:.2f} ms, max "
        f"{stats.max_lag_ms:.1f} ms; step p50/p99/p99.9 {step[0]:.3f}/{step[1]:.3f}/{step[2]:.3f} ms, max "
        f"{getattr(stats, 'max_step_ms', float('nan')):.1f} ms"
    )
    if download is not None:
        took, size, during, stage_line = download
        print(
            f"download: {size / 1e6:.2f} MB in {took:.1f} s (click to file); the loop meanwhile: {during['steps']} "
            f"steps, {during['late']} late ({during['late_pct']:.2f} %), {during['resyncs']} resyncs"
        )
        print(f"  of it: {stage_line}")
    worst = max(rows, key=lambda r: r["late_pct"]) if rows else None
    if worst is not None:
        print(f"worst minute: {worst['late_pct']:.2f} % late with the host stealing {worst['steal_pct']:.1f} %")


if __name__ == "__main__":
    main()
