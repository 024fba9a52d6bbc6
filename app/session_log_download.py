"""*Download session log*: the session's MCAP log, sent to the browser that asked.

The log is produced in memory (no server paths): the session's ``session_log()`` returns
the MCAP bytes (in a :class:`telemanip.server.RemoteSession` the viewer builds them from the
engine's spool, which it reads itself), and ``client.send_file_download`` sends them. Only the
control holder's button works (:class:`telemanip_app.telemanip_app.TelemanipApp` checks).

The browser's own download notice (viser's client) gives the size as ``21.0M``: binary units
(1 M = 2^20 bytes), divided by 1024 while the figure is 100 or more, one decimal rounded half
up. :func:`size_text` makes the same figure, its unit named (``21.0 MiB``), for this page's
notice and for the event line, so that the three agree.
"""

import time
from decimal import ROUND_HALF_UP, Decimal

import viser

#: The button's label and tooltip.
LABEL = "Download session log"
HINT = "MCAP (Foxglove, mcap): joint states, tip, RCM error, master input, law and gains, events, transforms"

_UNITS = ("B", "KiB", "MiB", "GiB", "TiB", "PiB")


def size_text(size_bytes: int) -> str:
    """A file's size as the browser's download notice gives it, with the binary unit named (``21.0 MiB``)."""
    size, unit = float(size_bytes), 0
    while size >= 100 and unit < len(_UNITS) - 1:
        size /= 1024
        unit += 1
    # JavaScript's toFixed(1) rounds the exact double half up; so does Decimal here
    return f"{Decimal(size).quantize(Decimal('0.1'), ROUND_HALF_UP)} {_UNITS[unit]}"


def send_session_log(client: viser.ClientHandle, data: bytes) -> str:
    """Send ``data`` (an MCAP file) to ``client`` as a download; returns the file name."""
    name = time.strftime("telemanip-session-%Y%m%d-%H%M%S.mcap")
    client.send_file_download(name, data, save_immediately=True)
    client.add_notification("Session log", f"{name}: {size_text(len(data))}", auto_close_seconds=4.0)
    return name
