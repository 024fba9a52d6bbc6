"""The page's render resolution, per page: full on a GPU; where WebGL runs in software, a quarter for the
scope picture (then following the page's own frame time, between a sixteenth and a half) and a half for
the room.

Why: a browser without a GPU draws WebGL in software (SwiftShader, llvmpipe), and there the
picture is bound by its pixels. Measured on this project's 2-core machine, one chromium
page at 1280 x 800 with the engine running, the panel docked beside a 892 x 800 picture, during
60 s of mouse drags on the picture (``tools/bench_app.py --scope``): 1.3 frames/s at full
resolution, 2.4 at half, 5.6 at a quarter (tissue, field stop and the room's inset drawn every
frame; docs/app.md). The room view too (measured 2026-12-25, the page at rest, the engine paused, the
GPU process's time a frame from a chromium trace, two rounds): 209-350 ms at full resolution, 124-141 ms
at a half, 76-95 ms at a quarter; and each such frame holds the page's main thread (the software
compositor reads the frame back), so a page at full resolution answered a click in 1-3 s. The room
keeps a half (its labels and thin lines stay legible), the picture a quarter. The picture is upscaled to
the page's size, so it looks soft but moves; on a GPU nothing is lost at full resolution.

How: viser 1.1.1 has no server API for a page's pixel ratio. Its page keeps one setting for it,
the developer setting *Device Pixel Ratio* (viser's dev panel, or ``?fixedDpr=`` in the URL),
in a store it exposes for end-to-end tests as ``window.__viserTestpoints.devSettings``; and its
``RunJavascriptMessage`` runs a script in a page (:mod:`telemanip_app.page_script`).
:func:`set_picture_scale` sends one page a script that sets that store (the page decides "auto"
itself, from its WebGL renderer's name, as viser's own "Software WebGL rendering detected"
notice does). The browser test checks that the page's drawing buffer follows, so a viser
release that moves either fails there, not in front of a user.
"""

import json

import viser

from telemanip_app.page_script import run_in_page

#: The choices the View tab offers, "auto" first (the default).
CHOICES = ("auto", "full", "1/2", "1/4")

#: Render scale of each fixed choice (drawing-buffer pixels per CSS pixel, over the screen's own ratio).
SCALES = {"full": 1.0, "1/2": 0.5, "1/4": 0.25}

#: What "auto" picks for the scope picture where WebGL runs in software (on a GPU it picks full).
SOFTWARE_SCALE = 0.25

#: What "auto" picks for the room where WebGL runs in software (on a GPU the page keeps viser's own ratio).
ROOM_SOFTWARE_SCALE = 0.5

#: In software, "auto" starts the scope's picture at the scale above and then follows the page's own frame time
#: (:mod:`telemanip_app.render_pacing`): a step of twice fewer pixels when the last frames took over
#: :data:`AUTO_SLOW_MS` each, twice more under :data:`AUTO_FAST_MS`, between :data:`AUTO_MIN_RATIO` and
#: :data:`AUTO_MAX_RATIO` times the starting scale (1/16-1/2; the room keeps its half). Why: on this
#: machine a quarter-scale scope frame took 120 ms on a quiet host and 0.6-1.9 s beside other jobs
#: (two pages, issue 40); what a frame costs is the host's, and the scale is the part the page decides.
AUTO_MIN_RATIO = 0.25
AUTO_MAX_RATIO = 2.0
AUTO_SLOW_MS = 300.0
AUTO_FAST_MS = 100.0

#: The two views a page shows.
VIEWS = ("scope", "room")

#: A WebGL renderer whose name contains one of these draws in software (viser's own list).
SOFTWARE_RENDERERS = ("swiftshader", "llvmpipe", "softpipe", "software")

_SCRIPT = """(() => {
  const settings = window.__viserTestpoints && window.__viserTestpoints.devSettings;
  if (!settings) return;
  let scale = %(scale)s;
  if (scale === "auto") {
    if (window.__telemanipSoftwareWebgl === undefined) {
      const gl = document.createElement("canvas").getContext("webgl");
      const info = gl && gl.getExtension("WEBGL_debug_renderer_info");
      const name = info ? String(gl.getParameter(info.UNMASKED_RENDERER_WEBGL)).toLowerCase() : "";
      window.__telemanipSoftwareWebgl = %(software)s.some((word) => name.includes(word));
      const lose = gl && gl.getExtension("WEBGL_lose_context");
      if (lose) lose.loseContext();
    }
    scale = window.__telemanipSoftwareWebgl ? %(software_scale)s : %(hardware_scale)s;
    // in software the scale then follows the page's frame time (telemanip_app.render_pacing adapts it)
    window.__telemanipAutoScale = window.__telemanipSoftwareWebgl && %(adapts)s
      ? { scale, min: scale * %(min_ratio)s, max: scale * %(max_ratio)s, slowMs: %(slow_ms)s, fastMs: %(fast_ms)s }
      : null;
  } else {
    window.__telemanipAutoScale = null;
  }
  settings.set({ fixedDpr: scale === null ? null : scale * window.devicePixelRatio });
})();"""


def scale_script(choice: str | None, view: str = "scope") -> str:
    """The script that sets a page's render scale.

    Args:
        choice: one of :data:`CHOICES`, or None to give the page back its own (viser's adaptive) ratio.
        view: ``scope`` (the endoscope's picture) or ``room``: what "auto" picks in software WebGL
            (:data:`SOFTWARE_SCALE`, :data:`ROOM_SOFTWARE_SCALE`) and on a GPU (full; the room viser's own).

    Raises:
        ValueError: an unknown choice or view (named in the message).
    """
    if view not in VIEWS:
        raise ValueError(f"view {view!r} is not one of {', '.join(VIEWS)}")
    if choice is None:
        scale = "null"
    elif choice == "auto":
        scale = '"auto"'
    elif choice in SCALES:
        scale = repr(SCALES[choice])
    else:
        raise ValueError(f"picture resolution {choice!r} is not one of {', '.join(CHOICES)}")
    software = SOFTWARE_SCALE if view == "scope" else ROOM_SOFTWARE_SCALE
    hardware = "1.0" if view == "scope" else "null"
    return _SCRIPT % {
        "scale": scale,
        "software": json.dumps(SOFTWARE_RENDERERS),
        "software_scale": software,
        "hardware_scale": hardware,
        "adapts": "true" if view == "scope" else "false",
        "min_ratio": AUTO_MIN_RATIO,
        "max_ratio": AUTO_MAX_RATIO,
        "slow_ms": AUTO_SLOW_MS,
        "fast_ms": AUTO_FAST_MS,
    }


def set_picture_scale(client: viser.ClientHandle, choice: str | None, view: str = "scope") -> None:
    """Set ``client``'s render scale for ``view`` (None: its own again), for that page only."""
    run_in_page(client, scale_script(choice, view))
