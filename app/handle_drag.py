"""The master handle dragged in the room: only the holder's drag moves the arm; anyone else's snaps back."""

import numpy as np
import viser


class HandleDrag:
    """The orange ball's transform-control events, turned into the session's master input.

    Args:
        app: the app (its session, control lock, pages, values in use and drag probe).
    """

    def __init__(self, app) -> None:
        self.app = app

    def on_update(self, event: viser.TransformControlsEvent) -> None:
        """A drag's start, update or end from a page."""
        app, handle = self.app, event.target
        if not app.lock.is_holder(event.client_id) or app.restarting:
            if event.phase == "end" or event.phase == "start":
                app.allowed(event.client_id, "move the handle")
            handle.position = app.session.handle_position  # snap back: only the holder moves the arm
            return
        panel = app.panels.get(event.client_id)
        if panel is not None and event.phase == "start":
            panel.commit_pending(event)
            panel.found_the_handle()
        if event.phase == "start":
            app.drag_latency.armed = True
            if app.values["camera_frame"]:  # the picture's axes as they are now, frozen for this drag
                app.session.set_camera_frame(app.holder_optics())
        elif event.phase == "update":
            app.drag_latency.moved()  # from the first position of a drag to the first frame that shows it
        if event.phase == "end":
            app.session.move_handle(np.array(handle.position, float), dragging=False)
            app.session.end_drag()
        else:
            app.session.move_handle(np.array(handle.position, float), dragging=True)
