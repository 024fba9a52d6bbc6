"""The Task tab's live camera measures: how well the scope shows the instruments, as ``telemanip task`` scores it.

Computed in the viewer from the published states (about 30 a second) with the same
:class:`telemanip.tasks.CameraFollowMetrics` that ``telemanip task --instruments`` uses headless,
on the robot as it is (the true tip, not the display link's delayed copy). They start again when
the camera's mode changes, so a stretch on *manual* and one on *auto* can be compared.
"""

import numpy as np

from telemanip.model import EndoscopeCamera, Robot, Trocar
from telemanip.tasks import CameraFollowMetrics

#: How long a stretch must run before its figures are shown [s].
SHOW_AFTER_S = 1.0


class FollowMeasures:
    """The live measures and the line the Task tab shows.

    Args:
        robot: the nominal robot (its tip frame).
        trocar: the trocar (world to trocar frame).
    """

    def __init__(self, robot: Robot, trocar: Trocar) -> None:
        self.robot = robot
        self._to_trocar = np.linalg.inv(trocar.pose)
        self._camera = EndoscopeCamera(0.0, robot.tool.field_of_view_deg)
        self.metrics = CameraFollowMetrics(self._camera)
        self.mode: str | None = None
        self.text = "Camera measures: they start with the instruments in the picture."

    def update(self, state) -> None:
        """Score one published state (call from the display loop)."""
        if not state.instruments:
            return
        if state.camera_mode != self.mode:
            self.mode = state.camera_mode
            self.metrics = CameraFollowMetrics(self._camera)
        tips = {name: pose[:3, 3] for name, pose, _ in state.instruments}
        tip_pose = self._to_trocar @ self.robot.frame_pose(state.snapshot.q, "tip")
        self.metrics.update(state.snapshot.t, tip_pose, tips["PSM2"], tips["PSM1"])
        score = self.metrics.score()
        if score.duration_s < SHOW_AFTER_S:
            return
        self.text = (
            f"**Camera on {self.mode}** for {score.duration_s:.0f} s: both tools in view "
            f"**{100 * score.tools_in_view_fraction:.0f} %**, their midpoint centred "
            f"{100 * score.midpoint_centred_fraction:.0f} %; {score.camera_moves} camera moves, "
            f"{score.camera_path_mm:.0f} mm of scope path; horizon tilt mean {score.horizon_tilt_deg_mean:.1f} deg, "
            f"max {score.horizon_tilt_deg_max:.1f} deg"
        )
