"""Run a script in one page: the app's only way to change what viser's page does on its own.

viser 1.1.1 has no public API for it; its ``RunJavascriptMessage`` (which viser itself uses to
load Plotly) runs a script in the page that receives it. Every script the app sends goes
through :func:`run_in_page`, so a viser release that renames the message breaks one place.
The browser tests check each script's effect in a real page.
"""

import viser
from viser._messages import RunJavascriptMessage


def run_in_page(client: viser.ClientHandle, source: str) -> None:
    """Run the JavaScript ``source`` in ``client``'s page (that page only)."""
    client._websock_connection.queue_message(RunJavascriptMessage(source=source))
