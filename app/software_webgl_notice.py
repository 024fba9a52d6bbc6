"""viser's "Software WebGL rendering detected" notice closes itself after a while.

Why: where a browser draws WebGL in software, viser's page shows that notice and keeps it
until the user closes it, over the 3D view's upper left corner, for the whole session. It is
worth reading once; the View tab's *Picture resolution* says what the app does about it.

How: :data:`CLOSE_SCRIPT`, run once in each page on connect, looks for the notice every second
for its first :data:`WATCH_S` seconds and, :data:`SHOWN_S` seconds after the notice appears,
presses its own close button, as a person would.
"""

import viser

from telemanip_app.page_script import run_in_page

#: How long the notice stays once shown [s], and how long a page is watched for it [s].
SHOWN_S = 12.0
WATCH_S = 180.0

#: The notice's title (viser 1.1.1's words).
TITLE = "Software WebGL rendering detected"

CLOSE_SCRIPT = f"""(() => {{
  if (window.__telemanipWebglNotice) return;
  window.__telemanipWebglNotice = true;
  const started = performance.now();
  let seen = null;
  const timer = setInterval(() => {{
    const now = performance.now();
    const notice = [...document.querySelectorAll("[role=alert], .mantine-Notification-root")].find(
      (element) => element.textContent.includes({TITLE!r}));
    if (notice && seen === null) seen = now;
    if (notice && now - seen >= {1e3 * SHOWN_S:.0f}) {{
      const close = notice.querySelector("button");
      if (close) close.click();
      clearInterval(timer);
    }} else if (!notice && now - started > {1e3 * WATCH_S:.0f}) {{
      clearInterval(timer);
    }}
  }}, 1000);
}})();"""


def close_software_webgl_notice(client: viser.ClientHandle) -> None:
    """Have ``client``'s page close viser's software-WebGL notice :data:`SHOWN_S` seconds after it appears."""
    run_in_page(client, CLOSE_SCRIPT)
