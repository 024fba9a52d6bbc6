"""What to draw: the robot's visual meshes and their world poses for given joints (no viewer import).

The arm's meshes come from the URDF's visual elements (pinocchio's visual
``GeometryModel``), the endoscope's from :meth:`Endoscope.meshes` in the wrist frame.
A viewer adds each mesh once, then moves it to :meth:`RobotVisuals.poses` every frame.
"""

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import trimesh

from telemanip.model.robot import ASSET_DIR, URDF_PATH, Robot


@dataclass(frozen=True)
class VisualPart:
    """One rigid mesh of the robot.

    Attributes:
        name: unique name, e.g. ``link2`` or ``endoscope_shaft``.
        mesh: the geometry in the part's own frame [m].
        color: RGB 0-255.
    """

    name: str
    mesh: trimesh.Trimesh
    color: tuple[int, int, int]


_ARM_COLOR = (214, 214, 206)
_WRIST_COLOR = (120, 120, 124)
_SCOPE_COLORS = {"endoscope_head": (40, 40, 46), "endoscope_shaft": (60, 190, 90)}


class RobotVisuals:
    """Meshes and per-configuration poses of the arm and its endoscope.

    Args:
        robot: the robot to draw (its kinematics; the nominal one is fine).
    """

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self._model = robot.model
        self._data = robot.model.createData()
        arm_model = pin.buildModelFromUrdf(str(URDF_PATH))
        geometry = pin.buildGeomFromUrdf(
            arm_model, str(URDF_PATH), pin.GeometryType.VISUAL, package_dirs=[str(ASSET_DIR)]
        )
        parts, self._placements = [], []
        for obj in geometry.geometryObjects:
            name = obj.name.rsplit("_", 1)[0]
            color = _WRIST_COLOR if name in ("link4", "link5", "link6") else _ARM_COLOR
            parts.append(VisualPart(name, trimesh.load_mesh(obj.meshPath), color))
            self._placements.append((obj.parentJoint, obj.placement.homogeneous))
        self._wrist = robot.frame_id("wrist") if robot.tool is not None else None
        if robot.tool is not None:
            for name, mesh in robot.tool.meshes().items():
                parts.append(VisualPart(name, mesh, _SCOPE_COLORS.get(name, (90, 90, 90))))
        self.parts = tuple(parts)

    def poses(self, q: np.ndarray) -> list[np.ndarray]:
        """4x4 world pose of every part, in the order of :attr:`parts`, at joints ``q`` [rad]."""
        model, data = self._model, self._data
        pin.forwardKinematics(model, data, q)
        poses = [data.oMi[joint].homogeneous @ placement for joint, placement in self._placements]
        if self._wrist is not None:
            wrist = pin.updateFramePlacement(model, data, self._wrist).homogeneous
            poses += [wrist] * (len(self.parts) - len(poses))
        return poses
