"""viser's upload notice says "File uploaded successfully." before the app has read the file: say "received".

Why: viser's page announces an upload's end as a success when the bytes have arrived, before the
server has read them; a path the app then refuses showed "File uploaded successfully." and then
"Could not load the path" (seen in a session). The app's own word follows the upload: the path
replays (the page's message line says so) or it is refused (a notification says why).

How: :data:`RECEIVED_SCRIPT`, run once in each page on connect, listens for a file chosen in any
upload input (a ``change`` event, captured at the document) and, for the next
:data:`WATCH_S` seconds, rewrites viser's words in its notification (polled every 100 ms: no DOM
observer runs while nothing is uploaded, so a software-rendered page pays nothing for it).
"""

import viser

from telemanip_app.page_script import run_in_page

#: viser 1.1.1's words at an upload's end, and ours.
VISER_WORDS = "File uploaded successfully."
OUR_WORDS = "Received: the app checks the file now."

#: How long after a file is chosen its notice is watched [s] (a 2 MB upload took 1-3 s here).
WATCH_S = 30.0

RECEIVED_SCRIPT = f"""(() => {{
  if (window.__telemanipUploadNotice) return;
  window.__telemanipUploadNotice = true;
  document.addEventListener("change", (event) => {{
    if (!(event.target instanceof HTMLInputElement) || event.target.type !== "file") return;
    const started = performance.now();
    const timer = setInterval(() => {{
      for (const element of document.querySelectorAll(".mantine-Notification-description, [role=alert] div")) {{
        if (element.childElementCount === 0 && element.textContent === {VISER_WORDS!r}) {{
          element.textContent = {OUR_WORDS!r};
        }}
      }}
      if (performance.now() - started > {1e3 * WATCH_S:.0f}) clearInterval(timer);
    }}, 100);
  }}, true);
}})();"""


def say_received_on_upload(client: viser.ClientHandle) -> None:
    """Have ``client``'s page say "received", not "uploaded successfully", when a file has arrived."""
    run_in_page(client, RECEIVED_SCRIPT)
