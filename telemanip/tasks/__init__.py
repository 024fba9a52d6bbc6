"""Tasks and their scores: the camera-navigation task, the instruments' task and the trainers' measures.

:class:`CameraNavigationTask` (numbered targets brought to the picture's centre, scored as
validated trainers score it, :mod:`~telemanip.tasks.trainer_metrics`) and
:class:`CameraFollowMetrics` (how well the scope shows the instruments) are what the app scores
live and what ``telemanip task`` scores headless: :func:`score_path` runs a recorded master path
through the live pipeline, :func:`score_instruments` both tools on a recorded path with the scope
on auto, on a path or still. The paths: :mod:`~telemanip.tasks.task_path` (a scripted visit of
the targets), :mod:`~telemanip.tasks.bimanual_path` (the instruments' CSV and a seeded generator).
Uses the engine; no viser import.
"""

from telemanip.tasks.camera_metrics import CameraFollowMetrics, CameraFollowScore
from telemanip.tasks.camera_navigation import CameraNavigationTask, TaskCriteria, TaskScore
from telemanip.tasks.instrument_task import CAMERA_CHOICES, score_instruments
from telemanip.tasks.path_score import MASTER_RATE_HZ, score_path

__all__ = [
    "CAMERA_CHOICES",
    "MASTER_RATE_HZ",
    "CameraFollowMetrics",
    "CameraFollowScore",
    "CameraNavigationTask",
    "TaskCriteria",
    "TaskScore",
    "score_instruments",
    "score_path",
]
