"""The pages that look through the endoscope: each one's scope camera, lamp, field stop, steering and inset.

The endoscope view is a page's own (View tab, :mod:`telemanip_app.tabs.view_tab`): a watcher may
look out of the scope too. Entering it keeps the room camera the page had (given back on leaving),
puts the page's camera at the scope's tip with its optics, lights the scene with the scope's lamp,
draws the round field stop and the room's picture-in-picture, and turns the picture into the
steering surface (:class:`~telemanip_app.picture_steering.PictureSteering`: click to aim, drag to
pan, zoom and roll). For the control holder the handle follows: camera-frame mapping with the view
on, the room's axes with it off, and the task is scored with the holder's optics.
"""

import threading
from collections.abc import Callable

import numpy as np
import viser

from telemanip.model import JAW_LENGTH
from telemanip_app.picture_resolution import set_picture_scale
from telemanip_app.scope_overlay import ScopeOverlay
from telemanip_app.tabs.view_tab import optics_of


class ScopeViews:
    """Which pages look through the scope, with which optics, and what each one's view holds.

    Args:
        app: the app (its session, scene, anatomy, task, steering, panels and the values in use).
    """

    def __init__(self, app) -> None:
        self.app = app
        #: per page: its optics [deg] while it looks through the scope, None while it looks at the room
        self.optics: dict[int, float | None] = {}
        #: per page in the scope view: its lighting, field stop and steering backdrop, and its click callback
        self.overlays: dict[int, tuple[ScopeOverlay, Callable]] = {}
        self.lock = threading.Lock()  # a page leaving the scope vs the display loop moving its camera

    def in_scope(self, client_id: int) -> bool:
        """The page looks through the scope."""
        return self.optics.get(client_id) is not None

    def on_view(self, panel, event: viser.GuiEvent) -> None:
        """Endoscope view on/off, its optics or its resolution changed in ``panel``'s page."""
        app = self.app
        on = bool(panel.endoscope.value)
        angle = optics_of(panel)
        with self.lock:
            was_on = self.in_scope(panel.client_id)
            self.optics[panel.client_id] = angle if on else None
            if on and not was_on:  # keeps the room camera now, before the display loop moves it
                tip_pose = app.session.nominal.frame_pose(app.session.latest.snapshot.q, "tip")
                app.anatomy.look_through_scope(panel.client, tip_pose, angle)
                self._enter(panel.client, tip_pose, angle)
            if not on and was_on:
                self._leave(panel.client)
                app.anatomy.leave_scope(panel.client)
            if on and was_on:  # the resolution (or the optics) changed
                set_picture_scale(panel.client, panel.resolution.value)
            if not on and not was_on:  # the resolution changed in the room
                set_picture_scale(panel.client, panel.resolution.value, view="room")
        if app.lock.is_holder(panel.client_id) and not app.restarting:
            if app.task.optics_deg != angle:
                app.task.set_optics(angle)
            if on != was_on and on != app.values["camera_frame"]:
                app.apply("camera_frame", on)
                app.show_everywhere("camera_frame", on)
            elif on and app.values["camera_frame"]:
                app.session.set_camera_frame(angle)  # the optics changed

    def _enter(self, client: viser.ClientHandle, tip_pose: np.ndarray, optics: float) -> None:
        """The page's scope view: lamp light, field stop, steering backdrop and clicks."""
        app = self.app
        overlay = ScopeOverlay(
            client,
            app.anatomy.field_of_view_deg,
            app.safely_async("steer the scope", app.steering.on_drag),
            app.session.trocar,
        )
        overlay.follow(app.anatomy.camera_pose(tip_pose, optics), app.task.progress(), self._tool_tips())
        overlay.miniature.update(
            app.link_origins(app.session.latest.snapshot.q),
            tip_pose[:3, 3],
            np.array(app.scene.handle.position, float),
            app.instruments.shafts_world(),
        )
        on_click = app.safely("steer the scope", app.steering.on_click)
        client.scene.on_click()(on_click)
        self.overlays[client.client_id] = (overlay, on_click)
        panel = app.panels[client.client_id]
        set_picture_scale(client, panel.resolution.value)
        app.arrows.update(client, False)  # the handle's arrows would float inside the picture
        # in place of the room's hint (the orange ball is not this view's), worded for the page's role
        panel.set_view(True, trainer=bool(app.values["trainer"]))

    def _leave(self, client: viser.ClientHandle) -> None:
        entry = self.overlays.pop(client.client_id, None)
        self.app.steering.forget(client.client_id)
        if entry is not None:
            overlay, on_click = entry
            client.scene.remove_click_callback(on_click)
            overlay.remove()
            panel = self.app.panels.get(client.client_id)
            set_picture_scale(client, panel.resolution.value if panel else "auto", view="room")  # the room's again
            if panel is not None:
                panel.set_view(False)  # the picture's hint goes with the picture
        self.app.arrows.update(client, self.app.may_drag(client.client_id))

    def _tool_tips(self) -> np.ndarray:
        """The instruments' jaws as drawn: each one's wrist, middle and end, world [m] ((0, 3) without them).

        The inset keeps off them: the jaws reach :data:`~telemanip.model.JAW_LENGTH` beyond the tip
        frame's origin along its z axis, and at 35 mm from the camera that is a third of the picture.
        """
        points = [
            pose[:3, 3] + s * JAW_LENGTH * pose[:3, 2]
            for pose, _ in self.app.instruments.drawn().values()
            for s in (0.0, 0.5, 1.0)
        ]
        return np.array(points).reshape(-1, 3)

    def forget(self, client_id: int) -> None:
        """A page closed (its client-scoped nodes went with it). Call with :attr:`lock` held."""
        self.optics.pop(client_id, None)
        self.overlays.pop(client_id, None)

    def key(self) -> tuple:
        """What the views' cameras depend on beside the tip: every page's optics."""
        return tuple(sorted(self.optics.items()))

    def follow(self, tip_pose: np.ndarray, q: np.ndarray, progress) -> None:
        """Every page in the scope view to the scope's new pose, its marks and inset with it."""
        app = self.app
        with self.lock:
            origins = None
            clients = app.server.get_clients()
            tool_tips = self._tool_tips()
            for client_id, optics in self.optics.items():
                client = clients.get(client_id)
                if optics is None or client is None:
                    continue
                app.anatomy.look_through_scope(client, tip_pose, optics)
                entry = self.overlays.get(client_id)
                if entry is not None:
                    entry[0].follow(app.anatomy.camera_pose(tip_pose, optics), progress, tool_tips)
                    if origins is None:
                        origins = app.link_origins(q)
                    entry[0].miniature.update(
                        origins, tip_pose[:3, 3], np.array(app.scene.handle.position), app.instruments.shafts_world()
                    )
