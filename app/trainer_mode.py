"""Trainer mode: the camera task scored as a validated trainer scores it, the scope steered by hand only.

A click in the endoscope picture re-aims the scope so the clicked point comes to the centre
(:mod:`telemanip_app.picture_steering`): one click per target solves the task, and its score then
measures the clicks, not the steering. With *Trainer mode* on (Task tab, the control holder's
setting, shown on every page) a click in the picture is refused, with the reason on the page
that clicked, and nothing moves; dragging the picture (pan, shift-zoom, ctrl-roll) and the
master handle steer as ever. With it off a click aims as before, and while the task runs each
click that aimed is counted as an assisted move, and the score says so (not a trainer score).
"""

from collections.abc import Mapping

#: The checkbox (Task tab; one line in the panel's label column) and its hint.
LABEL = "Trainer mode"
HINT = "no click-to-aim: a click in the picture does not aim the scope, so the score is the hand's; drag to steer"

#: Why a click in the picture did nothing (said on the page's note line and in a notification).
REFUSAL = (
    "trainer mode is on (Task tab): a click does not aim the scope. Drag the picture to pan, "
    "shift-drag to zoom, ctrl-drag to roll, or drag the orange handle"
)


def click_refusal(values: Mapping[str, object]) -> str | None:
    """Why a click in the picture may not aim the scope now (``values``: the app's values in use), or None."""
    return REFUSAL if values.get("trainer") else None
