"""What a page shows while it looks through the scope: the scope's lamp alone, a round field stop, a steering backdrop.

All of it is client-scoped (viser 1.1.1: a client's scene nodes shadow the server's for that
page only), so the other pages keep their room:

* **lighting**: the room's default lights off and its ambient light shadowed by a dim one,
  so the picture is lit by the scope's own spot lamp (:mod:`telemanip_app.anatomy_view`,
  decay 2: inverse square), near tissue bright and far tissue dim;
* **field stop**: a black mask with a round hole the picture's height across, just beyond
  the near clip, moving with the camera: dark outside the optics' circle, as on a scope's monitor;
* **no room aids**: the master handle, its line to the tip, the commanded tip and the trail
  are hidden in this page (they would float across the picture);
* **the room as a picture-in-picture**: a live miniature of the arm, the patient and the handle
  in a corner of the picture, the lower left unless a task target would hide under it
  (:mod:`telemanip_app.room_miniature`);
* **the task's targets**: their numbers, and an arrow at the field stop's edge towards the
  current one when the picture does not show it (:mod:`telemanip_app.scope_targets`); the room's
  callouts of the targets are hidden (their leader lines would cross the picture);
* **steering backdrop**: a square beyond the far clip, behind everything the picture shows.
  A drag on it (or on the mask) is the page's drag of the picture
  (:class:`telemanip_app.picture_steering.PictureSteering`): it intercepts the gesture, so the
  page's own camera does not orbit away from the scope. The page picks only the nodes that
  listen to the pointer, so the tissue in front does not hide it; and beyond the far clip it is
  never drawn. (It used to be a transparent disc in front of the picture: in software WebGL
  that one invisible layer cost a quarter of every frame, 225 ms of 750-1300 ms measured at
  1280 x 800, because a transparent mesh is shaded and blended even at opacity 0.)
"""

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
import viser

from telemanip.model import EndoscopeCamera, Trocar, quaternion_wxyz
from telemanip_app.instrument_view import BALLS_NODE
from telemanip_app.room_miniature import RoomMiniature, choose_corner
from telemanip_app.scope_targets import ARROW_LENGTH, ScopeTargets, picture_points

if TYPE_CHECKING:
    from telemanip_app.task_panel import TaskProgress

#: Distance of the field stop in front of the camera [m] (just beyond the 4 mm near clip).
STOP_DEPTH = 0.0042

#: The mask's outer half size at that depth [m]: covers a picture up to 3.5 times as wide as high.
STOP_HALF_SIZE = 0.0075

#: Distance of the steering backdrop [m]: beyond the far clip, so it is picked but never drawn.
BACKDROP_DEPTH = 1.2 * EndoscopeCamera().far

#: The backdrop's half size [m]: covers a picture up to 3.5 times as wide as high at that depth (70 deg view).
BACKDROP_HALF_SIZE = 3.5 * BACKDROP_DEPTH * np.tan(np.radians(35.0))

#: Ambient light left in the scope view (the cavity's light scattered back; the room's is 0.6).
SCOPE_AMBIENT = 0.08

#: The room's aids that would float inside the picture (the handle's ball and its line to the tip, the
#: commanded tip, the tip's trail, the targets' callouts): hidden for this page by hidden client-scoped
#: namesakes. (The handle's arrows too, by :class:`telemanip_app.handle_arrows.HandleArrows`, which decides
#: them for every page.)
ROOM_AIDS = ("/master_ball", "/master_link", "/tip_command", "/tip_trail", "/target_labels", BALLS_NODE)

#: What the inset costs where it hides something: the current target (or the arrow to it), a done
#: target, a pending one. The inset goes to the corner that hides the least.
HIDE_COST = {"current": 100.0, "tool": 80.0, "pointer": 50.0, "done": 10.0, "pending": 1.0}

#: Clearance kept around a tool's tip in the picture [half heights]: its jaws and a little shaft.
TOOL_TIP_CLEARANCE = 0.12

#: Gestures the mask and the backdrop listen to: (button, modifier); what they do is PictureSteering's.
GESTURES = (("left", None), ("left", "shift"), ("left", "cmd/ctrl"), ("left", "alt"))


def field_stop_mesh(
    half_height: float, half_size: float = STOP_HALF_SIZE, sections: int = 96
) -> tuple[np.ndarray, np.ndarray]:
    """A square mask with a round hole (camera axes, z = 0).

    Args:
        half_height: the hole's radius [m] (the picture's half height at the mask's depth).
        half_size: the mask's outer half size [m].
        sections: segments of the circle.

    Returns:
        (vertices, faces).
    """
    angles = np.linspace(0.0, 2.0 * np.pi, sections, endpoint=False)
    circle = np.column_stack([np.cos(angles), np.sin(angles), np.zeros(sections)])
    inner = half_height * circle
    # each inner point's partner on the square, along the same ray
    outer = half_size * circle / np.abs(circle[:, :2]).max(axis=1, keepdims=True)
    outer[:, 2] = 0.0
    faces = []
    for i in range(sections):
        j = (i + 1) % sections
        faces += [(i, sections + i, sections + j), (i, sections + j, j)]
    return np.vstack([inner, outer]), np.array(faces, np.int32)


class ScopeOverlay:
    """The client-scoped lighting, field stop and steering backdrop of one page in the scope view.

    Args:
        client: the page.
        field_of_view_deg: the scope's vertical field of view [deg].
        on_drag: called with each drag event on the backdrop or the mask.
        trocar: the trocar (places the room's miniature, the picture-in-picture).
    """

    def __init__(self, client: viser.ClientHandle, field_of_view_deg: float, on_drag: Callable, trocar: Trocar) -> None:
        self.client = client
        scene = client.scene
        scene.configure_default_lights(enabled=False, cast_shadow=False)
        self.ambient = scene.add_light_ambient("/lights/ambient", intensity=SCOPE_AMBIENT)  # shadows the room's
        self.hidden = [scene.add_frame(name, show_axes=False, visible=False) for name in ROOM_AIDS]
        self.frame = scene.add_frame("/scope_view", show_axes=False)
        radius = STOP_DEPTH * np.tan(0.5 * np.radians(field_of_view_deg))
        mask_v, mask_f = field_stop_mesh(radius)
        self.mask = scene.add_mesh_simple(
            "/scope_view/field_stop",
            mask_v + [0.0, 0.0, STOP_DEPTH],
            mask_f,
            color=(0, 0, 0),
            side="double",
            flat_shading=True,
        )
        corners = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]])
        corners = corners * [BACKDROP_HALF_SIZE, BACKDROP_HALF_SIZE, 0.0] + [0.0, 0.0, BACKDROP_DEPTH]
        self.backdrop = scene.add_mesh_simple(
            "/scope_view/steering_backdrop",
            corners,
            np.array([[0, 1, 2], [0, 2, 3]], np.int32),
            color=(0, 0, 0),
            side="double",
        )
        for node in (self.mask, self.backdrop):
            for button, modifier in GESTURES:
                node.on_drag(button, modifier=modifier)(on_drag)
        self.miniature = RoomMiniature(scene, "/scope_view", trocar, field_of_view_deg)
        self.targets = ScopeTargets(scene, "/scope_view", field_of_view_deg)
        self.field_of_view_deg = float(field_of_view_deg)
        self._out_of_tissue = -np.asarray(trocar.pose, float)[:3, 2]  # world: from the tissue towards the trocar

    def follow(
        self, camera_pose: np.ndarray, progress: "TaskProgress | None" = None, tool_tips: np.ndarray | None = None
    ) -> None:
        """Put the mask and the backdrop in front of the camera (4x4 world pose, OpenCV axes).

        With the task's ``progress``, also the targets' numbers, the arrow to the current target;
        with it or the tools' tips (world [m]), the inset's corner, which hides neither.
        """
        self.frame.wxyz = tuple(quaternion_wxyz(camera_pose[:3, :3]))
        self.frame.position = tuple(camera_pose[:3, 3])
        if progress is None:
            if tool_tips is not None and len(tool_tips):
                self.miniature.place(self.inset_corner(camera_pose, None, tool_tips))
            return
        self.targets.show_numbers(progress.positions, progress.numbers, self._out_of_tissue)
        current = progress.current
        self.targets.point_to(
            camera_pose,
            None if current is None else progress.positions[current],
            None if current is None else progress.numbers[current],
        )
        self.miniature.place(self.inset_corner(camera_pose, progress, tool_tips))

    def inset_corner(
        self, camera_pose: np.ndarray, progress: "TaskProgress | None", tool_tips: np.ndarray | None = None
    ) -> str:
        """The inset's corner that hides the least of the targets the picture shows, the arrow and the tools' tips."""
        points, weights, margins = [], [], []
        if progress is not None:
            seen = picture_points(camera_pose, progress.positions, self.field_of_view_deg)
            states = [
                "current" if k == progress.current else "done" if k < progress.done else "pending"
                for k in range(len(progress.positions))
            ]
            for k in np.flatnonzero(seen.shown):
                points.append(seen.xy[k])
                weights.append(HIDE_COST[states[k]])
                margins.append(seen.radius[k])
            arrow = self.targets.pointer_xy()
            if arrow is not None:
                points.append(arrow)
                weights.append(HIDE_COST["pointer"])
                margins.append(0.5 * ARROW_LENGTH)
        if tool_tips is not None and len(tool_tips):
            tips = picture_points(camera_pose, np.asarray(tool_tips, float), self.field_of_view_deg)
            for k in np.flatnonzero(tips.shown):
                points.append(tips.xy[k])
                weights.append(HIDE_COST["tool"])
                margins.append(TOOL_TIP_CLEARANCE)
        if not points:
            return self.miniature.corner
        return choose_corner(np.array(points), np.array(weights), np.array(margins), self.miniature.corner)

    def remove(self) -> None:
        """Give the page its room back: lights on, the mask, the backdrop and the targets' marks gone."""
        scene = self.client.scene
        self.targets.remove()
        self.frame.remove()
        self.ambient.remove()
        for node in self.hidden:
            node.remove()
        scene.configure_default_lights(enabled=True, cast_shadow=False)
