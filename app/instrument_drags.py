"""The instruments' handles dragged in a page: the holder's drag moves the tool, anyone else's is refused.

The holder's drag sends each position to the engine (the port's limits and the fixture act there);
the ball follows the hand while the drag lasts (:class:`~telemanip_app.instrument_view.InstrumentView`
puts it back on the tip after). A watcher's drag, or one while the engine restarts, is refused, told
to that page once at its start and end, and snapped back.
"""

from typing import Any

import numpy as np
import viser


class InstrumentDrags:
    """Turns the instruments' handle drags into the engine's instrument targets.

    Args:
        app: the :class:`~telemanip_app.telemanip_app.TelemanipApp` (control lock, session, pages,
            messages; not imported here: it imports this module).
    """

    def __init__(self, app: Any) -> None:
        self.app = app

    def on_drag(self, name: str, event: viser.TransformControlsEvent) -> None:
        """A drag of instrument ``name``'s handle (never raises into viser)."""
        self.app.safely("move an instrument", lambda event: self._move(name, event))(event)

    def _move(self, name: str, event: viser.TransformControlsEvent) -> None:
        app = self.app
        view = app.instruments
        if not app.lock.is_holder(event.client_id) or app.restarting:
            if event.phase in ("start", "end"):
                app.allowed(event.client_id, "move an instrument")
            view.dragging.discard(name)
            view.snap_back(name)
            return
        if event.phase == "start":
            view.dragging.add(name)
            panel = app.panels.get(event.client_id)
            if panel is not None:
                panel.found_the_handle()
        position = np.array(event.target.position, float)
        view.balls[name].position = tuple(position)
        app.session.set_instrument_target(name, app.session.trocar.to_trocar(position))
        if event.phase == "end":
            view.dragging.discard(name)
