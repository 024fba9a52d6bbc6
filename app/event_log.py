"""The event log as the page shows it: newest first, repeats coalesced, a fixed number of lines."""

import html
import re
from collections.abc import Sequence

from telemanip.engine import SafetyEvent
from telemanip_app.fixed_box import fixed_box

#: Entries the page keeps.
EVENT_LINES = 6

#: Lines the events box is tall (it scrolls to the rest). Five, not six: with six, a first load could settle
#: 7 px past a 1280 x 800 window, its panel's scrollbar narrowing the text so that it wrapped to keep
#: itself (seen in 3 of 18 first loads); with five the panel fits with the scrollbar too, so it goes.
EVENT_BOX_LINES = 5


def coalesce(events: Sequence[SafetyEvent], lines: int = EVENT_LINES) -> list[str]:
    """The last ``lines`` distinct entries, newest first; a run of events of one kind is one line.

    A run is consecutive events of the same kind and severity whose messages differ only in their
    numbers (``joint 2 commands 218.6 N m`` repeats ``joint 2 commands 205.1 N m``; a take and a
    release of control are two runs); it shows the newest message and how many there were.
    """
    runs: list[tuple[SafetyEvent, int]] = []
    for event in reversed(events):
        if runs and _same_kind(runs[-1][0], event):
            runs[-1] = (runs[-1][0], runs[-1][1] + 1)
            continue
        if len(runs) == lines:
            break
        runs.append((event, 1))
    return [event.format() + (f"  (x{count})" if count > 1 else "") for event, count in runs]


def events_box(events: Sequence[SafetyEvent]) -> str:
    """The events box: each event whole (a refusal's reason must be readable), long ones wrapped, old ones scrolled."""
    lines = coalesce(events)
    return fixed_box(
        "<b>Events</b> (newest first)<br>" + ("<br>".join(html.escape(line) for line in lines) if lines else "none"),
        lines=EVENT_BOX_LINES,
        monospace=True,
        wrap=True,
        scroll=True,
    )


_NUMBER = re.compile(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def _same_kind(a: SafetyEvent, b: SafetyEvent) -> bool:
    """Whether two events repeat each other: kind, severity and message alike but for the numbers."""
    return a.kind == b.kind and a.severity == b.severity and _NUMBER.sub("#", a.message) == _NUMBER.sub("#", b.message)
