"""The task targets' numbers in the room view: a row of callouts below the patient, each joined to its target.

At the app's default room camera the five targets lie within 25 x 30 px of each other, right
behind the master handle's ball (1280 x 800): a number at each target read "12" for targets 1
and 2, and target 3's sat on the ball. So the numbers stand in a row below the targets as that
camera sees them, in the targets' left-to-right order (leader lines do not cross), 36 px apart,
each joined to its target by a thin line. viser draws a label at a fixed 12 px em whatever its
depth, so the layout is made in pixels of :data:`ROOM_CAMERA`, and each label is placed where its
pixel's ray passes the trocar's height: in front of the patient, above the table. From another
camera the row still stands there, joined to its targets. In the scope view the callouts are
hidden (:mod:`telemanip_app.scope_overlay`) and each target's number sits beside it instead
(:mod:`telemanip_app.scope_targets`).
"""

from dataclasses import dataclass

import numpy as np
import viser


@dataclass(frozen=True)
class RoomCamera:
    """The camera the layout is made for.

    Attributes:
        offset: its position from the trocar point, world [m].
        vertical_fov_deg: its vertical field of view [deg].
        height_px: the picture's height [CSS px].
    """

    offset: tuple[float, float, float] = (0.15, -0.72, 0.43)
    vertical_fov_deg: float = 75.0
    height_px: float = 800.0


#: The app's default room camera: telemanip_app's place for a new page (aimed at the trocar point,
#: world z up) and viser's default field of view, in a 1280 x 800 window. 0.85 m from the trocar, in
#: front of the patient and to the right of the arm's base (it was 1.3 m: the orange ball was a few pixels
#: wide at load; then 1.04 m from the base's side, where the PUMA filled the left half of the picture).
ROOM_CAMERA = RoomCamera()

#: The row's distance below the lowest target, and the labels' spacing in it [px at ROOM_CAMERA]:
#: a label is about 10 x 15 px (a 12 px em, measured on the page), so they stand well apart.
ROW_BELOW_PX, LABEL_SPACING_PX = 45.0, 36.0

#: The leader lines' colour and width [px].
LEADER_COLOR, LEADER_WIDTH = (90, 90, 90), 1.5


def camera_axes(position: np.ndarray, look_at: np.ndarray, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Columns right, up, forward of a camera at ``position`` looking at ``look_at`` (world)."""
    forward = np.asarray(look_at, float) - np.asarray(position, float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    return np.column_stack([right, np.cross(right, forward), forward])


def callout_positions(targets: np.ndarray, trocar_origin: np.ndarray, camera: RoomCamera = ROOM_CAMERA) -> np.ndarray:
    """Where each target's number goes (world [m]): the row under the targets as ``camera`` sees them.

    Args:
        targets: (n, 3) the targets, world [m].
        trocar_origin: the trocar point (the camera looks at it), world [m].
        camera: the camera the row is laid out for.

    Returns:
        (n, 3) the labels' anchors (the top centre of each label), world [m].
    """
    targets = np.asarray(targets, float)
    position = np.asarray(trocar_origin, float) + camera.offset
    axes = camera_axes(position, trocar_origin)
    local = (targets - position) @ axes  # right, up, forward
    pixels = 0.5 * camera.height_px / np.tan(0.5 * np.radians(camera.vertical_fov_deg))  # per unit of x/z
    screen = pixels * local[:, :2] / local[:, 2:3]  # px from the picture's centre, x right, y up
    row_y = screen[:, 1].min() - ROW_BELOW_PX
    order = np.argsort(screen[:, 0], kind="stable")
    row_x = screen[:, 0].mean() + (np.arange(len(targets)) - 0.5 * (len(targets) - 1)) * LABEL_SPACING_PX
    anchors = np.empty_like(targets)
    height = float(np.asarray(trocar_origin, float)[2])
    for slot, k in enumerate(order):
        ray = axes @ np.array([row_x[slot] / pixels, row_y / pixels, 1.0])  # through the label's pixel
        # where the ray passes the trocar's height: in front of the patient, above the table, so
        # the leader line from the target inside runs through the translucent skin, not the table top
        anchors[k] = position + ray * (height - position[2]) / ray[2]
    return anchors


class TargetLabels:
    """The callouts in the server's scene (every page in the room sees them).

    Args:
        scene: the server's scene.
        targets: (n, 3) the targets, world [m].
        numbers: their numbers.
        trocar_origin: the trocar point, world [m].
    """

    def __init__(
        self, scene: viser.SceneApi, targets: np.ndarray, numbers: list[int], trocar_origin: np.ndarray
    ) -> None:
        #: where each label's top centre is, world [m]
        self.anchors = callout_positions(targets, trocar_origin)
        scene.add_frame("/target_labels", show_axes=False)
        self.labels = [
            scene.add_label(f"/target_labels/{number}", str(number), position=tuple(anchor), anchor="top-center")
            for number, anchor in zip(numbers, self.anchors, strict=True)
        ]
        self.leaders = scene.add_line_segments(
            "/target_labels/leaders",
            np.stack([np.asarray(targets, float), self.anchors], axis=1),
            LEADER_COLOR,
            thickness=LEADER_WIDTH,
            thickness_units="screen",
        )
