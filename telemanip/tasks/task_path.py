"""A scripted master path through the camera-navigation task's targets: what ``telemanip task`` runs by default.

From the home target the path visits each target in order: a minimum-jerk move to the tip
position that centres the target 50 mm away (:func:`~telemanip.engine.scope_aim.aim_at`, as a
click in the endoscope picture aims: inside the master's depth and angle limits, clear of the
virtual fixture's margin), then a hold. Each move lasts long enough that its peak speed
(1.875 x its length / its time, the minimum-jerk profile's) stays at :data:`PEAK_SPEED`, below
the live pipeline's 50 mm/s tip speed limit, so the limit never acts. The rows are the app
recorder's: ``t,x,y,z`` [s, m, trocar frame] at its 50 Hz, in its number format, which the
path CSV reader of ``telemanip run --scenario path`` and ``telemanip task`` reads.

The shipped ``assets/paths/camera_task.csv`` is :func:`camera_task_csv` of the default patient
(the test suite checks it byte for byte); to write it again::

    python -m telemanip.tasks.task_path assets/paths/camera_task.csv
"""

import sys
from pathlib import Path

import numpy as np

from telemanip.engine.master import MasterLimits
from telemanip.engine.patient import Patient, default_patient
from telemanip.engine.scope_aim import aim_at
from telemanip.engine.session import RECORD_RATE_HZ
from telemanip.sim.trajectory import minimum_jerk

#: Peak tip speed of each move [m/s] (the live pipeline caps the tip at 0.05 m/s).
PEAK_SPEED = 0.03

#: Shortest move [s] and the hold on each target [s] (the task asks for a 1 s hold; the arm
#: settles on the tremor filter's 2 Hz cutoff within about 0.4 s of a move's end).
MIN_MOVE_S = 1.0
HOLD_S = 1.5

#: Rest at the home target before the first move [s].
START_REST_S = 0.5

#: Name of the shipped path (``assets/paths/<name>.csv``).
CAMERA_TASK = "camera_task"


def camera_task_points(patient: Patient, limits: MasterLimits | None = None) -> list[np.ndarray]:
    """The home target, then the tip position that centres each target (trocar frame) [m]."""
    limits = limits or MasterLimits()
    fixture = patient.fixture
    points = [np.array([0.0, 0.0, 0.10])]  # the trocar's home target
    for target in patient.targets:
        shaft = points[-1] / np.linalg.norm(points[-1])  # 0 deg optics: the view is the shaft
        aim = aim_at(target.position, shaft, shaft, limits, fixture.distance, fixture.margin)
        if aim.tip is None:
            raise RuntimeError(f"target {target.number} cannot be centred: {aim.refusal}")
        points.append(aim.tip)
    return points


def camera_task_csv(patient: Patient, limits: MasterLimits | None = None) -> str:
    """The scripted visit of every target as the recorder writes it: ``t,x,y,z`` [s, m, trocar frame]."""
    points = camera_task_points(patient, limits)
    moves = []  # (start time [s], from, to, duration [s])
    t = START_REST_S
    for start, goal in zip(points[:-1], points[1:], strict=True):
        move_s = max(MIN_MOVE_S, 1.875 * float(np.linalg.norm(goal - start)) / PEAK_SPEED)
        moves.append((t, start, goal, move_s))
        t += move_s + HOLD_S
    lines = ["t,x,y,z"]
    for k in range(int(np.ceil(t * RECORD_RATE_HZ)) + 1):
        time = k / RECORD_RATE_HZ
        begun = [move for move in moves if move[0] <= time]
        if begun:
            t0, start, goal, move_s = begun[-1]
            p = start + minimum_jerk((time - t0) / move_s)[0] * (goal - start)
        else:
            p = points[0]
        lines.append(f"{time:.4f},{p[0]:.7f},{p[1]:.7f},{p[2]:.7f}")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    Path(sys.argv[1]).write_text(camera_task_csv(default_patient()))
