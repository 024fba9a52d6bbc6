"""Playwright helpers: Debian's chromium, and sending viser client messages from inside the page."""

import os
import shutil
from pathlib import Path

import pytest

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    # two pages in one browser: the one not in front would have its timers throttled to 1 Hz
    # (a drag paced by setTimeout would crawl), as a surgeon's second monitor would not
    "--disable-background-timer-throttling",
    "--disable-renderer-backgrounding",
    "--disable-backgrounding-occluded-windows",
]
ARTIFACTS = Path(__file__).resolve().parent.parent / "test-artifacts"

# The viser client keeps its websocket inside a Web Worker and asks it to send with
# postMessage({type: "send", message}); the worker msgpack-encodes the message. We keep a
# reference to that worker, so a test can send exactly what a drag of the gizmo sends.
CAPTURE_SOCKETS = """
(() => {
  const Native = window.Worker;
  window.__workers = [];
  window.Worker = function (...args) { const w = new Native(...args); window.__workers.push(w); return w; };
  window.Worker.prototype = Native.prototype;
  window.__viserSend = (message) => {
    for (const w of window.__workers) w.postMessage({ type: "send", message });
    return window.__workers.length;
  };
})();
"""


# The page's renders, counted where three.js starts each one: its clear of the canvas's WebGL
# context (viser draws on demand, so requestAnimationFrame ticks at 60 Hz even when nothing is
# drawn, and its count is not the picture's frame rate). Small canvases (viser's label atlas,
# a probe's 1 x 1 context) are not counted.
RENDER_COUNTER = """
(() => {
  window.__renders = [];
  for (const Context of [window.WebGL2RenderingContext, window.WebGLRenderingContext]) {
    if (!Context) continue;
    const clear = Context.prototype.clear;
    Context.prototype.clear = function (bits) {
      if (this.canvas && this.canvas.clientWidth > 200) window.__renders.push(performance.now());
      return clear.call(this, bits);
    };
  }
})();
"""


#: The page's drawing-buffer pixels per CSS pixel, of viser's WebGL canvas (found as viser's own tests find it).
RENDER_SCALE = "() => { const c = window.__viserMutable.canvas; return c.width / c.clientWidth; }"


def renders_per_second(page, action, *args):
    """The page's renders per second [1/s] while ``action(*args)`` runs (needs :data:`RENDER_COUNTER`)."""
    import time

    before, start = page.evaluate("() => window.__renders.length"), time.monotonic()
    action(*args)
    return (page.evaluate("() => window.__renders.length") - before) / (time.monotonic() - start)


def launch_chromium(playwright):
    """Chromium from apt. Missing: a failure under CI=true, a skip elsewhere."""
    if not (os.path.exists(CHROMIUM) or shutil.which("chromium")):
        message = f"{CHROMIUM} is missing (apt-get install -y chromium)"
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(message)
        pytest.skip(message)
    return playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)


DRAG_SCRIPT = """
async ([name, start, offset, steps]) => {
  window.__viserSend({ type: "TransformControlsDragStartMessage", name, owner: "" });
  for (let i = 1; i <= steps; i++) {
    const position = start.map((s, k) => s + offset[k] * i / steps);
    window.__viserSend({ type: "TransformControlsUpdateMessage", name, wxyz: [1, 0, 0, 0], position, owner: "" });
    await new Promise((resolve) => setTimeout(resolve, 20));
  }
  window.__viserSend({ type: "TransformControlsDragEndMessage", name, owner: "" });
}
"""


def send_drag(page, name, start, offset, steps=10):
    """Drag the transform control ``name`` from ``start`` by ``offset`` [m] in ``steps`` updates 20 ms apart,
    sending the messages the viser client sends for a drag of the gizmo (paced inside the page)."""
    page.evaluate(DRAG_SCRIPT, [name, [float(v) for v in start], [float(v) for v in offset], steps])
