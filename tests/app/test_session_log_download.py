"""The session log's size: one figure, the browser's, in this page's notice and in the event line."""

import pytest
from test_app import HOLDER, app, event  # noqa: F401 - the app fixture, used by name

from telemanip_app.session_log_download import size_text


@pytest.mark.parametrize(
    ("size", "text"),
    [
        (22_000_000, "21.0 MiB"),  # the 22.00 MB, which the browser called 21.0M
        (99, "99.0 B"),
        (100, "0.1 KiB"),  # divided once the figure reaches 100
        (102_399, "100.0 KiB"),  # 99.9990 KiB, rounded
        (102_400, "0.1 MiB"),
        (20 * 2**20 + 2**18, "20.3 MiB"),  # 20.25 exactly: JavaScript's toFixed rounds half up, Python half to even
        (150 * 2**30, "0.1 TiB"),
    ],
)
def test_the_size_is_what_the_browsers_download_notice_shows(size, text):
    """viser's client: divide by 1024 while 100 or more, toFixed(1), units B K M G T P."""
    assert size_text(size) == text


def test_the_notice_and_the_event_line_give_the_same_size(app):  # noqa: F811 - the fixture
    holder = app.panels[HOLDER]
    app.session.advance(300)
    app.on_button(holder, "session_log", event(holder.buttons["session_log"], HOLDER))
    ((name, data),) = app.pages[HOLDER].downloads
    shown = size_text(len(data))
    assert ("Session log", f"{name}: {shown}") in app.pages[HOLDER].notifications
    (line,) = [e.message for e in app.session.events if e.kind == "session_log"]
    assert line.startswith(f"{shown} sent to client {HOLDER}") and line.endswith(name)
