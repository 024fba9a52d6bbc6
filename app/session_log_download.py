"""*Download session log*: the session's MCAP log, sent to the browser that asked.

The log is produced in memory (no server paths): the session's ``session_log()`` returns
the MCAP bytes (in a :class:`telemanip.teleop.RemoteSession` the engine process builds
them), and ``client.send_file_download`` sends them. Only the control holder's button
works (:class:`telemanip_app.telemanip_app.TelemanipApp` checks).
"""

import time

import viser

#: The button's label and tooltip.
LABEL = "Download session log"
HINT = "MCAP (Foxglove, mcap): joint states, tip, RCM error, master input, law and gains, events, transforms"


def send_session_log(client: viser.ClientHandle, data: bytes) -> str:
    """Send ``data`` (an MCAP file) to ``client`` as a download; returns the file name."""
    name = time.strftime("telemanip-session-%Y%m%d-%H%M%S.mcap")
    client.send_file_download(name, data, save_immediately=True)
    client.add_notification("Session log", f"{name}: {len(data) / 1e6:.2f} MB", auto_close_seconds=4.0)
    return name
