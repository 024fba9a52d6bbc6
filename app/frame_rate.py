"""The page's frame rate, shown on the page where it renders WebGL in software.

Why (issue 40): a user whose page drew a frame every few seconds had nothing on the page to say so;
the drags and the panel seemed to hang. Where the browser has a GPU nothing is shown.

How: :data:`READOUT_SCRIPT`, run once in each page on connect (after
:mod:`telemanip_app.render_pacing`, whose ``window.__telemanipRender`` it reads), puts a small line in
the 3D view's lower right corner, clear of the control panel (docked to the right of the canvas)
and of the picture's inset (lower left), and once a second writes in it the renders of the last
:data:`WINDOW_S` seconds and the last frames' cost: "2.4 frames/s, 180 ms a frame (software
rendering)". It lets the pointer through. The element carries ``data-telemanip-frame-rate`` for the
tests and the benchmarks.
"""

import viser

from telemanip_app.page_script import run_in_page

#: The window the frame rate is counted over [s].
WINDOW_S = 5.0

#: How often the readout is rewritten [ms].
REFRESH_MS = 1000

#: The words after the numbers.
SUFFIX = "(software rendering)"

READOUT_SCRIPT = f"""(() => {{
  if (window.__telemanipFrameRate) return;
  window.__telemanipFrameRate = true;
  const line = document.createElement("div");
  line.setAttribute("data-telemanip-frame-rate", "");
  Object.assign(line.style, {{
    position: "fixed", zIndex: 5, pointerEvents: "none", display: "none",
    font: "12px/1.3 sans-serif", color: "#fff", background: "rgba(0, 0, 0, 0.55)",
    padding: "2px 6px", borderRadius: "3px", whiteSpace: "nowrap",
  }});
  document.body.appendChild(line);
  setInterval(() => {{
    const state = window.__telemanipRender;
    const m = window.__viserMutable;
    if (!state || !state.software || !m || !m.canvas) {{ line.style.display = "none"; return; }}
    const now = performance.now();
    const recent = state.starts.filter((t) => now - t <= {1e3 * WINDOW_S:.0f}).length;
    const cost = state.costMs > 0 ? `, ${{Math.round(state.costMs)}} ms a frame` : "";
    line.textContent = `${{(recent / {WINDOW_S:g}).toFixed(1)}} frames/s${{cost}} {SUFFIX}`;
    const box = m.canvas.getBoundingClientRect();
    line.style.right = `${{Math.max(0, window.innerWidth - box.right) + 8}}px`;
    line.style.bottom = `${{Math.max(0, window.innerHeight - box.bottom) + 8}}px`;
    line.style.display = "block";
  }}, {REFRESH_MS});
}})();"""


def show_frame_rate(client: viser.ClientHandle) -> None:
    """Have ``client``'s page show its frame rate where it renders in software (once per page)."""
    run_in_page(client, READOUT_SCRIPT)
