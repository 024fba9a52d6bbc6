"""The 3D scene: the arm posed from pinocchio, the room, the master handle, the tip ghost and trail.

The master handle is what a newcomer must find: a large orange ball with a gizmo, drawn
over everything, starting on the tip, with a thin line from it to the tip (at a motion
scale below 1 the two drift apart, and the line shows how they relate). While the
clutch is on the ball turns grey and says so.
"""

import numpy as np
import pinocchio as pin
import viser

from telemanip.model import Robot, RobotVisuals, Trocar, quaternion_wxyz
from telemanip_app.environment import operating_room

#: Shaft colours as the RCM error passes 1 mm and 2 mm.
SHAFT_GREEN, SHAFT_AMBER, SHAFT_RED = (60, 190, 90), (240, 170, 30), (220, 50, 40)

#: Tip positions kept in the trail, and the trail's colour at its newest end.
TRAIL_POINTS = 200
TRAIL_COLOR = np.array([80, 200, 255], float)
BACKGROUND = np.array([245, 245, 245], float)

#: The master handle's ball: its colour, its colour while the clutch is on, its radius [m].
HANDLE_COLOR, HANDLE_CLUTCHED_COLOR, HANDLE_RADIUS = (255, 120, 0), (150, 150, 150), 0.035
LINK_COLOR = (255, 120, 0)

#: The ball's label and where it hangs from the ball's centre [m] (above it, clear of the ball).
HANDLE_LABEL = "master handle"
LABEL_OFFSET = (-0.08, 0.0, 0.08)


def shaft_color(rcm_error_mm: float) -> tuple[int, int, int]:
    """Green below 1 mm of RCM error, amber below 2 mm, red above."""
    if rcm_error_mm < 1.0:
        return SHAFT_GREEN
    if rcm_error_mm < 2.0:
        return SHAFT_AMBER
    return SHAFT_RED


#: Smallest joint motion that is sent to the pages [rad]. At rest the realistic servo loop hunts
#: by a fraction of an encoder count (up to 1.5e-5 rad on joint 4 over 3 s); each new pose makes
#: every page redraw (0.3-0.5 s a frame in software WebGL with the anatomy: the page dropped from
#: 41 to 2-3 frames/s). 2e-5 rad moves a point of the arm (reach under 1 m) by at most 20 um, far
#: below a pixel of the room view.
POSE_DEADBAND_RAD = 2e-5

#: Tip travel that adds a point to the trail [m] (the hunting at rest is tens of um).
TRAIL_STEP_M = 1e-4


class ArmScene:
    """Everything in the 3D view, updated from the session's published state.

    Args:
        server: the viser server.
        robot: the robot to draw.
        trocar: the trocar (room placement).
        handle_position: where the master handle starts (world) [m].
    """

    def __init__(self, server: viser.ViserServer, robot: Robot, trocar: Trocar, handle_position: np.ndarray) -> None:
        self.server = server
        self.trocar = trocar
        scene = server.scene
        scene.set_up_direction("+z")
        # no HDRI: it blocks a software-rendered page for many seconds; light the room ourselves
        scene.configure_environment_map(hdri=None)
        scene.configure_default_lights(enabled=True, cast_shadow=False)
        scene.add_light_ambient("/lights/ambient", intensity=0.6)
        for part in operating_room(trocar):
            scene.add_mesh_simple(
                f"/room/{part.name}",
                part.mesh.vertices,
                part.mesh.faces,
                color=part.color,
                opacity=part.opacity if part.opacity < 1.0 else None,
                cast_shadow=False,
                receive_shadow=False,
            )
        self.visuals = RobotVisuals(robot)
        self.frames = []
        self.shaft = None
        for part in self.visuals.parts:
            frame = scene.add_frame(f"/robot/{part.name}", show_axes=False)
            mesh = scene.add_mesh_simple(
                f"/robot/{part.name}/mesh", part.mesh.vertices, part.mesh.faces, color=part.color, cast_shadow=False
            )
            if part.name == "endoscope_shaft":
                self.shaft = mesh
            self.frames.append(frame)
        self.handle = scene.add_transform_controls(
            "/master_handle",
            scale=0.22,
            line_width=4.0,
            disable_rotations=True,
            disable_sliders=True,  # arrows only: what the hint says to drag
            position=tuple(handle_position),
            depth_test=False,
        )
        # a sibling, not a child of the gizmo (a child mesh of transform controls is not drawn):
        # the display loop moves it with the handle
        self.ball = scene.add_icosphere(
            "/master_ball", radius=HANDLE_RADIUS, color=HANDLE_COLOR, position=tuple(handle_position)
        )
        # labels draw over everything: the handle can be found even where it sits inside the patient. They
        # hang from the ball, not the arrows: a page that may not drag has no arrows but still sees the ball's name
        self.name_label = scene.add_label("/master_ball/name", HANDLE_LABEL, position=LABEL_OFFSET)
        self.clutch_label = scene.add_label(
            "/master_ball/clutch", "CLUTCH ON: the tip holds", visible=False, position=LABEL_OFFSET
        )
        self.link = scene.add_line_segments(
            "/master_link",
            np.zeros((1, 2, 3)),
            np.array(LINK_COLOR, np.uint8),
            thickness=2.0,
            thickness_units="screen",
        )
        self._link_ends: np.ndarray | None = None
        self._clutched = False
        self.ghost = scene.add_icosphere("/tip_command", radius=0.004, color=(255, 120, 0), opacity=0.6)
        self._trail = np.zeros((0, 3))
        self._trail_changed = False
        self.trail = None
        self._shaft_color = SHAFT_GREEN
        self._last_q: np.ndarray | None = None
        self._last_ghost: np.ndarray | None = None

    def set_robot(self, q: np.ndarray) -> None:
        """Pose every part for joints ``q`` [rad] (nothing is sent if the arm has not moved)."""
        if self._last_q is not None and np.abs(q - self._last_q).max() < POSE_DEADBAND_RAD:
            return
        self._last_q = np.array(q, float)
        for frame, pose in zip(self.frames, self.visuals.poses(q), strict=True):
            frame.position = pose[:3, 3]
            frame.wxyz = quaternion_wxyz(pose[:3, :3])

    def set_link(self, handle_world: np.ndarray, tip_world: np.ndarray) -> None:
        """Draw the line from the handle to the tip (world) [m] (nothing is sent if neither moved)."""
        ends = np.array([handle_world, tip_world], float)
        if self._link_ends is not None and np.abs(ends - self._link_ends).max() < 2e-4:
            return
        self._link_ends = ends
        self.link.points = ends[None]
        self.ball.position = ends[0]

    def set_clutch(self, engaged: bool) -> None:
        """Show the clutch state on the handle."""
        if engaged == self._clutched:
            return
        self._clutched = engaged
        self.ball.color = HANDLE_CLUTCHED_COLOR if engaged else HANDLE_COLOR
        self.clutch_label.visible = engaged
        self.name_label.visible = not engaged

    def set_rcm_error(self, rcm_error_mm: float) -> None:
        """Colour the shaft by the RCM error."""
        color = shaft_color(rcm_error_mm)
        if color != self._shaft_color and self.shaft is not None:
            self.shaft.color = color
            self._shaft_color = color

    def set_tip_command(self, tip_trocar: np.ndarray) -> None:
        """Move the ghost marker to the commanded tip (trocar frame) [m]."""
        if self._last_ghost is not None and np.array_equal(tip_trocar, self._last_ghost):
            return
        self._last_ghost = np.array(tip_trocar, float)
        self.ghost.position = self.trocar.to_world(tip_trocar)

    def add_trail_point(self, tip_world: np.ndarray) -> None:
        """Append the actual tip (world) to the trail; older points fade into the background."""
        if len(self._trail) and np.abs(self._trail[-1] - tip_world).max() < TRAIL_STEP_M:
            return  # the tip rests (or hunts by an encoder count): the trail stays as it is
        self._trail = np.vstack([self._trail, tip_world])[-TRAIL_POINTS:]
        self._trail_changed = True

    def draw_trail(self) -> None:
        """Redraw the fading trail."""
        points = self._trail
        if len(points) < 2 or not self._trail_changed:
            return
        self._trail_changed = False
        segments = np.stack([points[:-1], points[1:]], axis=1)
        fade = np.linspace(0.0, 1.0, len(segments))[:, None]
        colors = (BACKGROUND + fade * (TRAIL_COLOR - BACKGROUND)).astype(np.uint8)
        colors = np.repeat(colors[:, None, :], 2, axis=1)
        if self.trail is None:
            self.trail = self.server.scene.add_line_segments(
                "/tip_trail", segments, colors, thickness=3.0, thickness_units="screen"
            )
        else:
            self.trail.points = segments
            self.trail.colors = colors

    def clear_trail(self) -> None:
        """Forget the trail (after a reset)."""
        self._trail = np.zeros((0, 3))

    @staticmethod
    def endoscope_camera(tip_pose: np.ndarray, optics_deg: float) -> tuple[np.ndarray, np.ndarray]:
        """Camera (wxyz, position) looking out of the tip along the shaft, tilted by the optics angle.

        viser cameras follow the OpenCV convention (look along +z, up is -y); the tip frame's
        z points out of the scope, so the camera is the tip frame turned about its x axis.
        """
        tilt = pin.utils.rotate("x", np.radians(optics_deg))
        rotation = tip_pose[:3, :3] @ tilt
        return quaternion_wxyz(rotation), tip_pose[:3, 3].copy()
