"""The two instruments in the scene, and the handles the surgeon's hands drag them by.

Each instrument is drawn whole (:mod:`telemanip.model.instruments`): a 5 mm shaft of the working
length, from its tip back through its port and out of the patient, the handle's body at its far
end, and two jaws at the tip that open with the jaw angle. It is in the shared scene, so the room
view and the scope's picture both show it (and the picture-in-picture draws its shaft,
:mod:`telemanip_app.room_miniature`).

The handles: one ball with arrows per instrument at its tip target (blue: the right hand's PSM1,
green: the left hand's PSM2), as the orange ball is the scope's. The holder drags them in the room
view; a watcher's page has no arrows (:mod:`telemanip_app.handle_arrows`) and a forged drag is
refused and snapped back. Between drags each ball sits on its instrument's tip, wherever the tip
was sent (a program over the API, a limit, the fixture).
"""

from collections.abc import Callable

import numpy as np
import trimesh
import viser

from telemanip.model import JAW_LENGTH, SHAFT_DIAMETER, WORKING_LENGTH, quaternion_wxyz

#: Each instrument's colour: the ball, the handle's body and the label (PSM1 the right hand's, PSM2 the left's).
COLORS = {"PSM1": (40, 110, 230), "PSM2": (30, 170, 90)}
#: What the page calls them.
LABELS = {"PSM1": "right tool (PSM1)", "PSM2": "left tool (PSM2)"}
#: Where each ball's label hangs from it, world [m]: apart and below the scope handle's, so the three read.
LABEL_OFFSETS = {"PSM1": (0.1, 0.0, -0.03), "PSM2": (-0.1, 0.0, -0.03)}
#: The shafts' colour (steel).
SHAFT_COLOR = (170, 175, 185)
#: The handles' balls: radius [m], and the arrows' scale.
BALL_RADIUS, ARROWS_SCALE = 0.012, 0.12
#: Smallest tip motion or jaw change sent to the pages [m, rad]: a quarter pixel of the scope's picture at 50 mm.
DEADBAND = 2e-5
#: The scene node the handles' arrows hang under (hidden where a page may not drag them).
HANDLES_NODE = "/instrument_handles"
#: ... and the balls' (hidden in the scope's picture, where they would cover the jaws).
BALLS_NODE = "/instrument_balls"


def _box(size: tuple[float, float, float], centre: tuple[float, float, float]) -> trimesh.Trimesh:
    box = trimesh.creation.box(extents=size)
    box.apply_translation(centre)
    return box


class InstrumentView:
    """The instruments and their handles in the shared scene.

    Args:
        server: the viser server.
        trocar_pose: 4x4 pose of the trocar frame in the world.
        on_drag: called with (instrument name, the handle's event) for each drag of a handle.
    """

    def __init__(self, server: viser.ViserServer, trocar_pose: np.ndarray, on_drag: Callable) -> None:
        scene = server.scene
        self.trocar_pose = np.asarray(trocar_pose, float)
        self.frames: dict[str, viser.FrameHandle] = {}
        self.jaws: dict[str, tuple[viser.FrameHandle, viser.FrameHandle]] = {}
        self.handles: dict[str, viser.TransformControlsHandle] = {}
        self.balls: dict[str, viser.MeshHandle] = {}
        self._drawn: dict[str, tuple[np.ndarray, float]] = {}
        #: the instruments whose handle is being dragged now (its ball follows the hand, not the tip)
        self.dragging: set[str] = set()
        shaft = trimesh.creation.cylinder(radius=0.5 * SHAFT_DIAMETER, height=WORKING_LENGTH, sections=12)
        shaft.apply_translation((0.0, 0.0, -0.5 * WORKING_LENGTH))  # from the tip (origin) back along -z
        body = _box((0.012, 0.025, 0.09), (0.0, 0.012, -WORKING_LENGTH - 0.045))
        jaw = _box((0.0012, 0.0045, JAW_LENGTH), (0.0, 0.0, 0.5 * JAW_LENGTH))
        for name, color in COLORS.items():
            frame = scene.add_frame(f"/instruments/{name}", show_axes=False)
            scene.add_mesh_simple(f"/instruments/{name}/shaft", shaft.vertices, shaft.faces, color=SHAFT_COLOR)
            scene.add_mesh_simple(f"/instruments/{name}/body", body.vertices, body.faces, color=color)
            pair = []
            for side in ("a", "b"):
                hinge = scene.add_frame(f"/instruments/{name}/jaw_{side}", show_axes=False)
                # the jaws in the tool's colour: in the scope's picture the shafts alone look alike
                scene.add_mesh_simple(f"/instruments/{name}/jaw_{side}/mesh", jaw.vertices, jaw.faces, color=color)
                pair.append(hinge)
            self.frames[name], self.jaws[name] = frame, (pair[0], pair[1])
            handle = scene.add_transform_controls(
                f"{HANDLES_NODE}/{name}",
                scale=ARROWS_SCALE,
                line_width=3.0,
                disable_rotations=True,
                disable_sliders=True,
                depth_test=False,
            )
            handle.on_update(lambda event, name=name: on_drag(name, event))
            self.handles[name] = handle
            self.balls[name] = scene.add_icosphere(f"{BALLS_NODE}/{name}", radius=BALL_RADIUS, color=color)
            scene.add_label(f"{BALLS_NODE}/{name}/label", LABELS[name], position=LABEL_OFFSETS[name])

    def to_world(self, pose_trocar: np.ndarray) -> np.ndarray:
        return self.trocar_pose @ pose_trocar

    def update(self, instruments: tuple) -> bool:
        """Pose each instrument from the state's ``(name, 4x4 pose in the trocar frame, jaw [rad])``; returns
        whether any moved (nothing is sent for one at rest)."""
        moved = False
        for name, pose_trocar, jaw in instruments:
            drawn = self._drawn.get(name)
            pose = self.to_world(pose_trocar)
            if drawn is not None and np.abs(pose - drawn[0]).max() < DEADBAND and abs(jaw - drawn[1]) < DEADBAND:
                handle = self.handles[name]
                if name not in self.dragging and np.abs(np.subtract(handle.position, pose[:3, 3])).max() > DEADBAND:
                    handle.position = tuple(pose[:3, 3])  # a drag that ended beyond a limit: back on the tip
                    self.balls[name].position = tuple(pose[:3, 3])
                continue
            moved = True
            self._drawn[name] = (pose, jaw)
            frame = self.frames[name]
            frame.position = tuple(pose[:3, 3])
            frame.wxyz = tuple(quaternion_wxyz(pose[:3, :3]))
            for hinge, sign in zip(self.jaws[name], (1.0, -1.0), strict=True):
                half = 0.5 * sign * jaw  # each jaw turns half the opening about the hinge (the tip frame's x)
                c, s = np.cos(half), np.sin(half)
                hinge.wxyz = tuple(quaternion_wxyz(np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])))
            if name not in self.dragging:
                self.handles[name].position = tuple(pose[:3, 3])
            self.balls[name].position = tuple(pose[:3, 3] if name not in self.dragging else self.handles[name].position)
        return moved

    def snap_back(self, name: str) -> None:
        """Put a handle back on its tip (a refused drag)."""
        drawn = self._drawn.get(name)
        if drawn is not None:
            self.handles[name].position = tuple(drawn[0][:3, 3])

    def drawn(self) -> dict[str, tuple[np.ndarray, float]]:
        """Each instrument's last drawn (4x4 world pose, jaw [rad])."""
        return dict(self._drawn)

    def shafts_world(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Each instrument's (far end, tip) in the world [m], for the picture-in-picture."""
        ends = []
        for pose, _ in self._drawn.values():
            ends.append((pose[:3, 3] - WORKING_LENGTH * pose[:3, 2], pose[:3, 3].copy()))
        return ends
