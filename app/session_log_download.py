"""The *Download session log* button: the session's MCAP log, sent to the browser that asked.

The log is produced in memory (no server paths): ``make_log()`` returns the MCAP bytes,
e.g. ``recorder.to_bytes`` of a :class:`telemanip.loop.SessionRecorder` attached to the
session's simulation, and ``client.send_file_download`` sends them.

Hook-up (for the lead): ``add_session_log_button(client.gui, client, make_log)`` in the
client's panel; in a :class:`RemoteSession` ``make_log`` asks the engine process for the bytes.
"""

import time
from collections.abc import Callable

import viser


def add_session_log_button(gui, client: viser.ClientHandle, make_log: Callable[[], bytes]):
    """Add the button to ``gui`` (a client's GUI api); returns its handle."""
    button = gui.add_button("Download session log", hint="MCAP: joint states, tip, RCM, master, events, transforms")

    @button.on_click
    def _(_event) -> None:
        data = make_log()
        name = time.strftime("telemanip-session-%Y%m%d-%H%M%S.mcap")
        client.send_file_download(name, data)
        client.add_notification("Session log", f"{name}: {len(data) / 1e6:.2f} MB", auto_close_seconds=4.0)

    return button
