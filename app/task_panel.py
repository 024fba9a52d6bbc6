"""The camera-navigation task of the app: started by the control holder, scored on the published states.

The task is scored in the viewer's process on the published states (about 30 a second),
with the same :class:`telemanip.tasks.CameraNavigationTask` that ``telemanip task`` uses
headless at 100 Hz. The fixture and limit hits come from the state's acting limits.

One task runs for the whole app (there is one arm); each page's *Task* tab shows
:attr:`TaskPanel.text` and :attr:`TaskPanel.button_label` (the app copies them there, so every
page shows the same label for the same state), and only the holder's *Start task* button works
(:class:`telemanip_app.telemanip_app.TelemanipApp` decides). :meth:`TaskPanel.progress` is what the
pages in the scope view mark (:mod:`telemanip_app.scope_targets`). A click that aimed the scope
while the task runs is counted as an assisted move (:meth:`TaskPanel.note_assisted_move`); in
trainer mode such clicks are refused (:mod:`telemanip_app.trainer_mode`).
"""

from dataclasses import dataclass

import numpy as np

from telemanip.engine import Patient
from telemanip.model import EndoscopeCamera, Robot, Trocar
from telemanip.tasks import CameraNavigationTask
from telemanip_app.anatomy_view import AnatomyView

#: Published states between two computations of the jerk while the task runs (about 2 a second).
JERK_EVERY_FRAMES = 15

#: The task button's label before the first start, and after it.
START_LABEL, RESTART_LABEL = "Start task", "Restart task"

#: The line before the first start.
IDLE_TEXT = (
    "Bring each numbered target, in order, to the **centre of the endoscope view**, 40-60 mm away, "
    "and hold it 1 s. Switch on *Endoscope view* (View tab), then press **Start task**."
)


@dataclass(frozen=True)
class TaskProgress:
    """Where the task stands, as the scope view marks it.

    Attributes:
        positions: (n, 3) the targets, world [m].
        numbers: their numbers.
        done: how many are done.
        current: index of the current target, or None when no task runs.
    """

    positions: np.ndarray
    numbers: list[int]
    done: int
    current: int | None

    @property
    def key(self) -> tuple[int, int | None]:
        """Changes exactly when what the marks show does."""
        return self.done, self.current


class TaskPanel:
    """The running camera-navigation task: start / restart, progress line and score.

    Args:
        patient: the targets.
        nominal: the robot (tip pose from the published joints).
        trocar: the trocar (tip pose in its frame).
        view: the anatomy view whose targets are coloured.
        optics_deg: the scope's optics angle [deg] (set with :meth:`set_optics`).
    """

    def __init__(
        self,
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
        self._positions = np.array([trocar.pose[:3, :3] @ t.position + trocar.pose[:3, 3] for t in patient.targets])
        self._numbers = [t.number for t in patient.targets]
        self.optics_deg = float(optics_deg)
        self.task: CameraNavigationTask | None = None
        self._frames = 0
        self._done = 0
        self._started = False
        #: the progress line (markdown), as every page shows it
        self.text = IDLE_TEXT

    @property
    def button_label(self) -> str:
        """The task button's label, the same on every page: *Start task* until the first start."""
        return RESTART_LABEL if self._started else START_LABEL

    def progress(self) -> TaskProgress:
        """The targets (world), how many are done and which is current (None when no task runs)."""
        task = self.task
        current = task.current if task is not None and not task.ended else None
        return TaskProgress(self._positions, self._numbers, self._done, current)

    def set_optics(self, optics_deg: float) -> None:
        """The scope's optics changed (the task restarts if it runs)."""
        self.optics_deg = float(optics_deg)
        if self.task is not None:
            self.start()

    def start(self) -> None:
        """Start (or restart) the task from its first target."""
        camera = EndoscopeCamera(self.optics_deg, self.nominal.tool.field_of_view_deg)
        self.task = CameraNavigationTask(self.patient.targets, camera)
        self._frames = 0
        self._done = 0
        self._started = True
        if self.view is not None:
            self.view.show_progress(0)

    def note_assisted_move(self) -> None:
        """A click aimed the scope: counted in the running task's score (nothing if none runs)."""
        task = self.task
        if task is not None:
            task.note_assisted_move()

    def update(self, state) -> None:
        """Score one published state and refresh the line (call from the display loop)."""
        task = self.task
        if task is None:
            return
        snapshot = state.snapshot
        tip_pose = self._to_trocar @ self.nominal.frame_pose(snapshot.q, "tip")
        acting = set(state.limits_acted)
        task.update(snapshot.t, tip_pose, snapshot.rcm_error, "fixture" in acting, bool(acting - {"fixture"}))
        # the jerk filters the whole path so far: twice a second, and once more at the end
        self._frames += 1
        score = task.score(jerk=task.ended or self._frames % JERK_EVERY_FRAMES == 0)
        self._done = score.completed
        if self.view is not None:
            self.view.show_progress(score.completed)
        trainer = "  \n" + score.format_trainer()
        if score.finished:
            self.text = "**Done.** " + score.format() + trainer
            self.task = None  # the score stays as it ended
        elif score.timed_out:
            limit = task.criteria.idle_timeout
            self.text = f"**Timed out**: idle {limit:.0f} s without a break. " + score.format() + trainer
            self.task = None
        else:
            target = task.targets[task.current]
            first = "" if task.moved else " · **move the scope to begin**"  # nothing counts before
            self.text = f"Target **{target.number}** ({target.tissue}){first} · " + score.format() + trainer
