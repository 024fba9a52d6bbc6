"""The task's targets in a page's scope view: their numbers, and an arrow to the current one when it is off the picture.

Client-scoped, under the page's scope-view frame (:mod:`telemanip_app.scope_overlay`), like the
field stop and the room's inset:

* **numbers**: each target's number beside it, as the room showed them before its callouts
  (:mod:`telemanip_app.target_labels`, hidden in this page: their leader lines would cross the picture);
* **pointer**: when the current target is not in the picture (outside the round field stop,
  behind the camera or beyond the far clip), a cyan arrow just inside the field stop's edge
  points the way to steer, with *target N* beside it. The way is the target's direction seen
  from the camera, projected on the picture's plane: for a target behind the camera too;
* :func:`picture_points`: where the targets sit in the picture, so the inset keeps clear of them.
"""

from dataclasses import dataclass

import numpy as np
import viser

from telemanip.model import EndoscopeCamera, quaternion_wxyz
from telemanip_app.anatomy_view import TARGET_CURRENT

#: Depth of the pointer in front of the camera [m]: beyond the 4 mm near clip, in front of the
#: room inset's card (4.15 mm) and the field stop (4.2 mm), so neither hides it.
POINTER_DEPTH = 0.0041

#: The arrow's tip, its length and its width, in half heights of the picture (the field stop is 1.0).
POINTER_RADIUS, ARROW_LENGTH, ARROW_WIDTH = 0.88, 0.12, 0.10

#: A target farther than this from the picture's centre [half heights] counts as off the picture:
#: the field stop's edge, less the sphere's own drawn radius at 50 mm (0.086).
IN_PICTURE = 0.9

#: Radius of a target's sphere [m] (telemanip_app.anatomy_view) and the room left around it for its
#: number [half heights: a 12 px label over the picture's 400 px half height at 1280 x 800, 0.045].
TARGET_RADIUS, LABEL_CLEARANCE = 0.003, 0.05

#: Where a target's number sits: this far out of the tissue, towards the trocar [m].
NUMBER_OFFSET = 0.006


@dataclass(frozen=True)
class PicturePoints:
    """Targets as the picture shows them.

    Attributes:
        xy: (n, 2) image coordinates in half heights from the centre (x right, y down; OpenCV).
        depth: (n,) depth along the view [m] (negative behind the camera).
        radius: (n,) each sphere's drawn radius with room for its number [half heights].
        shown: (n,) in front of the camera, within the clipping range and the field stop.
    """

    xy: np.ndarray
    depth: np.ndarray
    radius: np.ndarray
    shown: np.ndarray


def picture_points(camera_pose: np.ndarray, points: np.ndarray, field_of_view_deg: float) -> PicturePoints:
    """Where ``points`` (world [m]) sit in the picture of a camera at ``camera_pose`` (4x4, OpenCV axes)."""
    camera = EndoscopeCamera(0.0, field_of_view_deg)
    local = (np.atleast_2d(np.asarray(points, float)) - camera_pose[:3, 3]) @ camera_pose[:3, :3]
    depth = local[:, 2]
    scale = np.tan(0.5 * np.radians(field_of_view_deg))
    with np.errstate(divide="ignore", invalid="ignore"):
        xy = local[:, :2] / (np.abs(depth)[:, None] * scale)
        radius = TARGET_RADIUS / (np.abs(depth) * scale) + LABEL_CLEARANCE
    in_range = (depth > camera.near) & (depth < camera.far)
    shown = in_range & (np.hypot(xy[:, 0], xy[:, 1]) <= 1.0 + radius)
    return PicturePoints(xy, depth, radius, shown)


def pointer_angle(camera_pose: np.ndarray, point: np.ndarray, field_of_view_deg: float) -> float | None:
    """The pointer's direction in the picture [rad, from x right towards y down], or None if ``point`` is in it.

    Args:
        camera_pose: 4x4 world pose of the camera (OpenCV axes).
        point: the target (world) [m].
        field_of_view_deg: the vertical field of view [deg].
    """
    seen = picture_points(camera_pose, point, field_of_view_deg)
    in_range = EndoscopeCamera(0.0, field_of_view_deg).near < seen.depth[0] < EndoscopeCamera().far
    if in_range and np.hypot(*seen.xy[0]) <= IN_PICTURE:
        return None
    lateral = (np.asarray(point, float) - camera_pose[:3, 3]) @ camera_pose[:3, :2]
    if np.hypot(*lateral) < 1e-9:
        return 0.5 * np.pi  # straight behind: any way will do; down the picture
    return float(np.arctan2(lateral[1], lateral[0]))


class ScopeTargets:
    """One page's target numbers and pointer in the scope view.

    Args:
        scene: the page's own (client-scoped) scene.
        parent: the frame that follows the scope's camera.
        field_of_view_deg: the scope's vertical field of view [deg].
    """

    def __init__(self, scene: viser.SceneApi, parent: str, field_of_view_deg: float) -> None:
        self.scene = scene
        self.field_of_view_deg = float(field_of_view_deg)
        self.numbers: list = []
        h = POINTER_DEPTH * np.tan(0.5 * np.radians(field_of_view_deg))
        self.pointer = scene.add_frame(f"{parent}/target_pointer", show_axes=False, visible=False)
        # the arrow in the pointer's frame: its tip at the origin, pointing along +x
        back, side = -ARROW_LENGTH, 0.5 * ARROW_WIDTH
        arrow = h * np.array([[0.0, 0.0, 0.0], [back, side, 0.0], [back, -side, 0.0]])
        self.arrow = scene.add_mesh_simple(
            f"{parent}/target_pointer/arrow",
            arrow,
            np.array([[0, 1, 2]], np.int32),
            color=TARGET_CURRENT,
            side="double",
            flat_shading=True,
        )
        self.label = scene.add_label(
            f"{parent}/target_pointer/label",
            "",
            position=(-1.25 * ARROW_LENGTH * h, 0.0, 0.0),
            anchor="center-center",
        )
        self._h = h
        self._shown: tuple | None = None  # (angle, number) last drawn, None when hidden
        #: the pointer's direction now [rad], None while hidden
        self.angle: float | None = None

    def show_numbers(self, positions: np.ndarray, numbers: list[int], up: np.ndarray) -> None:
        """Label each target (world [m]) with its number, ``NUMBER_OFFSET`` along ``up`` (out of the tissue)."""
        if self.numbers:
            return
        for position, number in zip(positions, numbers, strict=True):
            self.numbers.append(
                self.scene.add_label(
                    f"/scope_target_numbers/{number}", str(number), position=tuple(position + NUMBER_OFFSET * up)
                )
            )

    def point_to(self, camera_pose: np.ndarray, target: np.ndarray | None, number: int | None) -> None:
        """Show the arrow towards ``target`` (world [m]) if the picture does not show it, else hide it."""
        angle = None if target is None else pointer_angle(camera_pose, target, self.field_of_view_deg)
        self.angle = angle
        if angle is None:
            if self._shown is not None:
                self.pointer.visible = False
                self._shown = None
            return
        shown = (round(angle, 3), number)
        if shown == self._shown:
            return  # nothing to send
        r = POINTER_RADIUS * self._h
        self.pointer.position = (r * np.cos(angle), r * np.sin(angle), POINTER_DEPTH)
        c, s = np.cos(angle), np.sin(angle)
        self.pointer.wxyz = tuple(quaternion_wxyz(np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])))
        if self._shown is None or self._shown[1] != number:
            self.label.text = f"target {number}"
        self.pointer.visible = True
        self._shown = shown

    def pointer_xy(self) -> np.ndarray | None:
        """Where the arrow sits in the picture [half heights, x right, y down], None while hidden."""
        if self.angle is None:
            return None
        r = POINTER_RADIUS - 0.5 * ARROW_LENGTH
        return np.array([r * np.cos(self.angle), r * np.sin(self.angle)])

    def remove(self) -> None:
        """The page left the scope view (the pointer goes with the scope-view frame)."""
        for label in self.numbers:
            label.remove()
        self.numbers = []
