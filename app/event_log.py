"""The event log as the page shows it: newest first, repeats coalesced, a fixed number of lines."""

from collections.abc import Sequence

from telemanip.teleop import SafetyEvent

#: Lines the page shows.
EVENT_LINES = 6


def coalesce(events: Sequence[SafetyEvent], lines: int = EVENT_LINES) -> list[str]:
    """The last ``lines`` distinct entries, newest first; a run of events of one kind is one line.

    A run is consecutive events of the same kind and severity (e.g. a watchdog trip and its
    clear count as two kinds); it shows the newest message and how many there were.
    """
    runs: list[tuple[SafetyEvent, int]] = []
    for event in reversed(events):
        if runs and runs[-1][0].kind == event.kind and runs[-1][0].severity == event.severity:
            runs[-1] = (runs[-1][0], runs[-1][1] + 1)
            continue
        if len(runs) == lines:
            break
        runs.append((event, 1))
    return [event.format() + (f"  (x{count})" if count > 1 else "") for event, count in runs]
