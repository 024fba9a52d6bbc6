"""A scripted master path through the camera-navigation task's targets: what ``telemanip task`` runs by default.

The path does what a competent camera holder does, within the arm's and the pipeline's limits:

* **the horizon level**: from the start it rolls the scope about its shaft until the patient's
  head is straight up in the picture, and keeps it there: as the shaft pivots, the arm carries
  the roll without spin (:mod:`telemanip.model.trocar_kinematics`) and the horizon drifts, so the
  path's roll follows the level roll at every row. The first levelling is a minimum-jerk turn
  peaking at :data:`ROLL_PEAK_SPEED`, under the live roll filter's 1 rad/s limit;
* **each target centred and held, then on to the next**: a minimum-jerk move to the tip
  position that centres the target 50 mm away (:func:`~telemanip.engine.scope_aim.aim_at`, as
  a click in the endoscope picture aims: inside the master's depth and angle limits, clear of
  the virtual fixture's margin), peaking at :data:`PEAK_SPEED`, under the live pipeline's
  50 mm/s tip speed limit. The path holds there while the task's hold runs: from the row at
  which its own tip first centres the target (the task's test, :class:`CameraNavigationTask`),
  plus the tremor filter's lag, the task's hold and :data:`HOLD_MARGIN_S`; then the next move
  starts. A longer wait would only add idle time and non-optimal view.

The rows are the app recorder's ``t,x,y,z`` [s, m, trocar frame] at its 50 Hz, in its number
format, with the roll about the shaft [rad] as a fifth column (``roll``, relative to the start:
the master handle's rotation), which the path CSV reader of ``telemanip task`` reads
(:class:`~telemanip.sim.trajectory.PathTrajectory`).

The shipped ``assets/paths/camera_task.csv`` is :func:`camera_task_csv` of the default patient
(the test suite checks it byte for byte); to write it again::

    python -m telemanip.tasks.task_path assets/paths/camera_task.csv
"""

import math
import sys
from pathlib import Path

import numpy as np

from telemanip.autocamera.rule import level_rotation
from telemanip.engine.master import MasterLimits
from telemanip.engine.patient import Patient, default_patient
from telemanip.engine.program_arm import roll_about_shaft
from telemanip.engine.scope_aim import aim_at
from telemanip.engine.session import RECORD_RATE_HZ
from telemanip.model.endoscope_camera import EndoscopeCamera
from telemanip.model.robot import puma560
from telemanip.model.trocar import default_trocar
from telemanip.model.trocar_kinematics import TrocarKinematics
from telemanip.tasks.camera_navigation import CameraNavigationTask, TaskCriteria

#: Peak tip speed of each move [m/s] (the live pipeline caps the tip at 0.05 m/s).
PEAK_SPEED = 0.04

#: Shortest move [s].
MIN_MOVE_S = 1.0

#: Peak roll speed of the first levelling [rad/s] (the live roll filter caps it at 1 rad/s).
ROLL_PEAK_SPEED = 0.8

#: The tremor filter's lag behind a moving target [s]: 2 / (2 pi 2 Hz) for its critically damped
#: second order at the 2 Hz cutoff, the lag of a ramp. The true tip centres a target that much
#: after the path's tip does.
TRACKING_LAG_S = 2.0 / (2.0 * math.pi * 2.0)

#: Held beyond the task's hold before the next move starts [s]: a camera holder's reaction to the
#: target shown done. It also covers the realistic servo loop and a link's jitter starting the hold
#: a little later than the path's tip predicts (the prediction met the run within 0.02 s, docs/task.md).
HOLD_MARGIN_S = 0.25

#: Rest at the home target before the first move [s] (a reaction time after *Start task*).
START_REST_S = 0.3

#: Name of the shipped path (``assets/paths/<name>.csv``).
CAMERA_TASK = "camera_task"


def default_kinematics() -> TrocarKinematics:
    """The trocar kinematics the session's arm has (the nominal robot with its endoscope, the default trocar)."""
    return TrocarKinematics(puma560(), default_trocar())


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


def _blend(s: np.ndarray) -> np.ndarray:
    """The minimum-jerk profile 10 s^3 - 15 s^4 + 6 s^5 on an array, s clipped to [0, 1]."""
    s = np.clip(np.asarray(s, float), 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


def _tip_pose(tip: np.ndarray) -> np.ndarray:
    """A 4x4 tip pose at ``tip`` looking along the shaft through the trocar (its roll: level; any roll
    centres alike with 0 deg optics)."""
    pose = np.eye(4)
    pose[:3, :3] = level_rotation(tip / np.linalg.norm(tip))
    pose[:3, 3] = tip
    return pose


def camera_task_rows(
    patient: Patient,
    limits: MasterLimits | None = None,
    kinematics: TrocarKinematics | None = None,
    criteria: TaskCriteria | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The scripted visit of every target at the recorder's rate.

    Args:
        patient: the targets and the fixture.
        limits: the master's depth and angle limits (the defaults if None).
        kinematics: the arm's trocar kinematics, for the roll that levels the horizon (the
            session's default arm if None).
        criteria: the task's centring, distance and hold (the defaults if None).

    Returns:
        (n,) times [s], (n, 3) tip targets [m, trocar frame], (n,) roll about the shaft since the
        start [rad].

    Raises:
        RuntimeError: a target cannot be centred, or the arm cannot roll level on the way.
    """
    criteria = criteria or TaskCriteria()
    kinematics = kinematics or default_kinematics()
    points = camera_task_points(patient, limits)
    task = CameraNavigationTask(patient.targets, EndoscopeCamera.of(kinematics.robot.tool, 0.0), criteria)
    dt = 1.0 / RECORD_RATE_HZ
    # the moves, each timed from when the previous target's hold has run
    moves = []  # (start time [s], from, to, duration [s])
    t = START_REST_S
    for start, goal, target in zip(points[:-1], points[1:], patient.targets, strict=True):
        move_s = max(MIN_MOVE_S, 1.875 * float(np.linalg.norm(goal - start)) / PEAK_SPEED)
        grid = np.arange(0.0, move_s + 0.5 * dt, dt)
        tips = start + _blend(grid / move_s)[:, None] * (goal - start)
        centred = np.array([task.is_centred(_tip_pose(tip), target) for tip in tips])
        if not centred[-1]:
            raise RuntimeError(f"target {target.number} is not centred at the end of its move")
        since = grid[len(centred) - np.argmin(centred[::-1])] if not centred.all() else 0.0
        moves.append((t, start, goal, move_s))
        # the true tip centres the target a filter's lag after the path's; then the hold, and a margin
        t = max(t + move_s, t + since + TRACKING_LAG_S + criteria.hold_time + HOLD_MARGIN_S)
    times = np.arange(int(np.ceil(t * RECORD_RATE_HZ)) + 1) / RECORD_RATE_HZ
    tips = np.empty((len(times), 3))
    for k, time in enumerate(times):
        begun = [move for move in moves if move[0] <= time]
        if begun:
            t0, start, goal, move_s = begun[-1]
            tips[k] = start + _blend((time - t0) / move_s) * (goal - start)
        else:
            tips[k] = points[0]
    return times, tips, _levelling_roll(times, tips, kinematics)


def _levelling_roll(times: np.ndarray, tips: np.ndarray, kinematics: TrocarKinematics) -> np.ndarray:
    """The roll since the start that levels the horizon along the path, after a first levelling turn.

    The arm carries the roll without spin from row to row (the live trocar solve's rule); the
    level roll is the one that puts the cranial direction straight up in the picture. The path's
    roll is their difference, its start eased in on a minimum-jerk turn at :data:`ROLL_PEAK_SPEED`
    (the live roll filter would otherwise take the home pose's 61 deg as one step, at its limit).

    Args:
        times: (n,) row times [s].
        tips: (n, 3) tip targets [m, trocar frame], from the trocar's home target.
        kinematics: the arm's trocar kinematics.

    Returns:
        (n,) roll about the shaft since the start [rad], right-handed about the tip's z axis.

    Raises:
        RuntimeError: a row is out of the arm's reach, or its roll out of the wrist's.
    """
    q = kinematics.home()
    level = np.empty(len(times))
    joints = []
    for k, tip in enumerate(tips):
        solution = kinematics.solve_report(tip, q)
        if solution.limits_acted:
            raise RuntimeError(f"the path's tip {tip.tolist()} m is not reachable: {solution.limits_acted}")
        q = solution.q
        joints.append(q)
        shaft = tip / np.linalg.norm(tip)
        wanted = roll_about_shaft(level_rotation(shaft), shaft)[0]
        level[k] = math.remainder(wanted - kinematics.roll_angle(q), 2.0 * math.pi)
    level = np.unwrap(level)
    turn_s = max(MIN_MOVE_S, 1.875 * abs(level[0]) / ROLL_PEAK_SPEED)
    eased = _blend((times - START_REST_S) / turn_s)
    rolls = level - (1.0 - eased) * level[0]
    for k in range(len(times)):  # the wrist must turn that far at every row
        if kinematics.roll_about_shaft(joints[k], rolls[k])[1] is not None:
            raise RuntimeError(f"the arm cannot roll the scope level at {times[k]:.2f} s")
    return rolls


def camera_task_csv(
    patient: Patient, limits: MasterLimits | None = None, kinematics: TrocarKinematics | None = None
) -> str:
    """The scripted visit of every target as the recorder writes it, with the roll: ``t,x,y,z,roll``
    [s, m, trocar frame, rad]."""
    times, tips, rolls = camera_task_rows(patient, limits, kinematics)
    lines = ["t,x,y,z,roll"]
    for time, p, roll in zip(times, tips, rolls, strict=True):
        lines.append(f"{time:.4f},{p[0]:.7f},{p[1]:.7f},{p[2]:.7f},{roll:.6f}")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    Path(sys.argv[1]).write_text(camera_task_csv(default_patient()))
