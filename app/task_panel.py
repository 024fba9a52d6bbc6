"""The camera-navigation task in the panel: start it, watch the current target, read the score.

The task is scored in the viewer's process on the published states (about 30 a second),
with the same :class:`telemanip.teleop.CameraNavigationTask` that ``telemanip task`` uses
headless at 100 Hz. The fixture and limit hits come from the state's acting limits.

Hook-up (for the lead): build one ``TaskPanel(server, patient, nominal, trocar, view)``
inside the panel's folder layout, and call ``panel.update(state)`` from the display loop
with the session's latest :class:`SessionState`. ``view`` is the :class:`AnatomyView`
whose targets it colours.
"""

import numpy as np
import viser

from app.anatomy_view import AnatomyView
from telemanip.model import EndoscopeCamera, Robot, Trocar
from telemanip.teleop import CameraNavigationTask, Patient


class TaskPanel:
    """Start / restart button, progress line and score of the camera-navigation task.

    Args:
        server: the viser server (the panel is shared by all clients).
        patient: the targets.
        nominal: the robot (tip pose from the published joints).
        trocar: the trocar (tip pose in its frame).
        view: the anatomy view whose targets are coloured.
        optics_deg: the scope's optics angle [deg] (set with :meth:`set_optics`).
    """

    def __init__(
        self,
        server: viser.ViserServer,
        patient: Patient,
        nominal: Robot,
        trocar: Trocar,
        view: AnatomyView | None = None,
        optics_deg: float = 0.0,
    ) -> None:
        self.patient = patient
        self.nominal = nominal
        self.view = view
        self._to_trocar = np.linalg.inv(trocar.pose)
        self.optics_deg = float(optics_deg)
        self.task: CameraNavigationTask | None = None
        with server.gui.add_folder("Camera-navigation task"):
            self.button = server.gui.add_button("Start task", hint="bring each numbered target to the centre, 40-60 mm")
            self.markdown = server.gui.add_markdown("Press **Start task**.")
        self.button.on_click(lambda _event: self.start())

    def set_optics(self, optics_deg: float) -> None:
        """The scope's optics changed (the task restarts if it runs)."""
        self.optics_deg = float(optics_deg)
        if self.task is not None:
            self.start()

    def start(self) -> None:
        """Start (or restart) the task from its first target."""
        camera = EndoscopeCamera(self.optics_deg, self.nominal.tool.field_of_view_deg)
        self.task = CameraNavigationTask(self.patient.targets, camera)
        self.button.label = "Restart task"
        if self.view is not None:
            self.view.show_progress(0)

    def update(self, state) -> None:
        """Score one published state and refresh the line (call from the display loop)."""
        task = self.task
        if task is None:
            return
        snapshot = state.snapshot
        tip_pose = self._to_trocar @ self.nominal.frame_pose(snapshot.q, "tip")
        acting = set(state.limits_acted)
        task.update(snapshot.t, tip_pose, snapshot.rcm_error, "fixture" in acting, bool(acting - {"fixture"}))
        score = task.score()
        if self.view is not None:
            self.view.show_progress(score.completed)
        if score.finished:
            self.markdown.content = "**Done.** " + score.format()
        else:
            target = task.targets[task.current]
            self.markdown.content = f"Target **{target.number}** ({target.tissue}) · " + score.format()
