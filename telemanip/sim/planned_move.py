"""Planned moves: a jump of the command (a click's re-aim, a roll button) as a minimum-jerk path the arm can follow.

A hand moves the master continuously and the tremor filter smooths it. A click in the picture or
*Roll +15 deg* is a step: through the filter alone its first sample accelerates at ``w^2`` times the
step (2 Hz cutoff: 158 m/s^2 per metre of jump), so a 20-mm re-aim or a 15-deg roll asked the
wrist for two to four times its torque limit (seen in a session: joint 6 commanded 42 and
86 N m against its 23 N m). Here such a step becomes a minimum-jerk path,

    s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5,    tau = t / T,

whose duration ``T`` is the shortest that keeps the move inside the arm's limits. The joints'
path ``q(s)`` does not depend on ``T`` (the trocar solve of each point of the path), so the move's
joint rates scale as ``1/T`` and its inertial and Coriolis torques as ``1/T^2`` exactly:
``tau_dyn(T) = (rnea(q, q', q'') - g(q)) / T^2`` with the rates of the ``T = 1`` move. ``T`` is
the largest of

* the torque's: every joint's dynamic torque at most :data:`TORQUE_SHARE` of its drive's limit
  (the rest is for gravity, friction the model does not know, and the feedback's correction);
* the speed's: every joint at most :data:`SPEED_SHARE` of its drive's speed limit;
* the command's own caps (the tip speed limit, the roll speed limit) at the path's peak,
  1.875 times its mean rate;
* :data:`MIN_DURATION`.

:class:`Glide` is what the live reference runs: the step is applied at once to the target (so a
hand that moves meanwhile keeps its own motion), less an offset that starts at the whole step and
falls to nothing on the minimum-jerk profile.
"""

import threading
from dataclasses import dataclass

import numpy as np

from telemanip.model.dynamics import Dynamics
from telemanip.model.trocar_kinematics import TrocarKinematics

#: Share of each joint's torque limit the move's own dynamics may take.
TORQUE_SHARE = 0.25

#: Share of each joint's speed limit the move may reach.
SPEED_SHARE = 0.5

#: Shortest planned move [s] (a tiny step still eases in and out).
MIN_DURATION = 0.2

#: Points of the path the joints are solved at (the torque's peak is found to about 1 % with 41).
PATH_SAMPLES = 41

#: Peak rate of the minimum-jerk profile over its mean rate (ds/dtau at tau = 1/2).
PEAK_OVER_MEAN = 1.875


def minimum_jerk(tau: float) -> float:
    """The minimum-jerk profile ``s`` at normalised time ``tau`` (clipped to [0, 1])."""
    tau = min(1.0, max(0.0, tau))
    return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)


class MinimumJerkMove:
    """A straight minimum-jerk path from one tip target to another.

    Args:
        start: where the target starts [m, trocar frame].
        goal: where it ends [m].
        start_t: the simulated time it starts [s].
        speed: its peak speed [m/s] (the duration follows: 1.875 distance / speed).
    """

    def __init__(self, start: np.ndarray, goal: np.ndarray, start_t: float, speed: float) -> None:
        self.start, self.goal, self.start_t = start.copy(), goal.copy(), start_t
        distance = float(np.linalg.norm(goal - start))
        self.duration = max(0.05, PEAK_OVER_MEAN * distance / speed)

    def target(self, t: float) -> np.ndarray:
        """The target at simulated time ``t`` [s]."""
        return self.start + (self.goal - self.start) * minimum_jerk((t - self.start_t) / self.duration)


@dataclass(frozen=True)
class Glide:
    """A step of the command eased in: the offset still to go is ``-step * (1 - s(tau))``.

    Attributes:
        start_step: the control step it starts at.
        steps: its duration [control steps].
        step: the whole step: tip displacement [m] (a 3-vector) or roll angle [rad] (a float).
    """

    start_step: int
    steps: int
    step: np.ndarray | float

    def remaining(self, step: int):
        """What is still to go at control step ``step`` (the step's sign: it is subtracted)."""
        return self.step * (1.0 - minimum_jerk((step - self.start_step) / self.steps))

    def done(self, step: int) -> bool:
        return step >= self.start_step + self.steps


@dataclass(frozen=True)
class MovePlan:
    """How long a planned move takes and what set it.

    Attributes:
        duration: the move's duration [s].
        bound: what set it: ``"torque of joint J"``, ``"speed of joint J"``, ``"tip speed"``,
            ``"roll speed"`` or ``"shortest move"``.
    """

    duration: float
    bound: str


def move_duration(
    path_q: np.ndarray,
    dynamics,
    torque_limit: np.ndarray,
    velocity_limit: np.ndarray,
    command_duration: tuple[float, str] = (0.0, ""),
) -> MovePlan:
    """The shortest minimum-jerk duration of a joint path inside the drives' limits.

    Args:
        path_q: (samples, joints) joint positions at ``s = minimum_jerk(k / (samples - 1))`` [rad],
            i.e. the path sampled uniformly in normalised time.
        dynamics: the nominal model's :class:`~telemanip.model.dynamics.Dynamics` (``rnea``, ``gravity``).
        torque_limit: each joint's drive torque limit [N m].
        velocity_limit: each joint's speed limit [rad/s].
        command_duration: the duration the command's own cap asks for [s], and its name.

    Returns:
        The duration and what bounds it.
    """
    path_q = np.asarray(path_q, float)
    samples = path_q.shape[0]
    h = 1.0 / (samples - 1)
    # rates of the T = 1 move by central differences in normalised time (ends: one-sided, at rest there)
    qd = np.gradient(path_q, h, axis=0)
    qdd = np.gradient(qd, h, axis=0)
    candidates = [(MIN_DURATION, "shortest move"), command_duration]
    speed = np.max(np.abs(qd), axis=0) / (SPEED_SHARE * velocity_limit)
    joint = int(np.argmax(speed))
    candidates.append((float(speed[joint]), f"speed of joint {joint + 1}"))
    worst = np.zeros(path_q.shape[1])
    for q, v, a in zip(path_q, qd, qdd, strict=True):
        worst = np.maximum(worst, np.abs(dynamics.rnea(q, v, a) - dynamics.gravity(q)))
    torque = np.sqrt(worst / (TORQUE_SHARE * torque_limit))
    joint = int(np.argmax(torque))
    candidates.append((float(torque[joint]), f"torque of joint {joint + 1}"))
    duration, bound = max(candidates, key=lambda c: c[0])
    return MovePlan(float(duration), bound)


def normalised_times(samples: int = PATH_SAMPLES) -> np.ndarray:
    """The path's parameter ``s`` at uniformly spaced normalised times (the samples :func:`move_duration` takes)."""
    return np.array([minimum_jerk(k / (samples - 1)) for k in range(samples)])


def tip_path(kinematics, q: np.ndarray, start: np.ndarray, goal: np.ndarray, samples: int = PATH_SAMPLES) -> np.ndarray:
    """The joints along a straight tip move through the trocar, uniformly in normalised time [rad].

    Args:
        kinematics: a :class:`~telemanip.model.trocar_kinematics.TrocarKinematics` this thread may use.
        q: the joints at ``start`` [rad].
        start: the tip where the move starts [m, trocar frame].
        goal: where it ends [m].
        samples: points of the path.
    """
    path = []
    for s in normalised_times(samples):
        q = kinematics.solve(start + s * (goal - start), q)  # each point seeded by the last: one branch
        path.append(q)
    return np.array(path)


def roll_path(kinematics, q: np.ndarray, angle: float, samples: int = PATH_SAMPLES) -> np.ndarray:
    """The joints along a roll of ``angle`` [rad] about the shaft, tip fixed, uniformly in normalised time [rad].

    A point the roll cannot reach (a joint limit, the wrist's singularity) keeps the joints of the last
    reachable one: the live reference stops the roll there too.
    """
    path, last = [], np.asarray(q, float)
    for s in normalised_times(samples):
        rolled, refused = kinematics.roll_about_shaft(q, s * angle)
        last = rolled if refused is None else last
        path.append(last)
    return np.array(path)


class MovePlanner:
    """Plans the live session's planned moves on the nominal model, in the caller's thread.

    It has its own kinematics and dynamics workspaces (the loop's are the loop's), and a lock,
    so pages' threads may plan at the same time as the loop steps.

    Args:
        robot: the nominal robot (model, drive limits).
        trocar: the trocar the scope goes through.
    """

    def __init__(self, robot, trocar) -> None:
        self._kinematics = TrocarKinematics(robot, trocar)
        self._dynamics = Dynamics(robot)
        self._torque_limit = np.asarray(robot.drive.torque_limit, float)
        self._velocity_limit = np.asarray(robot.drive.velocity_limit, float)
        self._lock = threading.Lock()

    def tip_move(self, q: np.ndarray, start: np.ndarray, goal: np.ndarray, max_speed: float) -> MovePlan:
        """The duration of a straight tip move from ``start`` to ``goal`` [m, trocar frame] from joints ``q``.

        ``max_speed``: the tip's speed limit [m/s].
        """
        distance = float(np.linalg.norm(np.asarray(goal, float) - np.asarray(start, float)))
        with self._lock:
            path = tip_path(self._kinematics, np.asarray(q, float), np.asarray(start, float), np.asarray(goal, float))
            return move_duration(
                path,
                self._dynamics,
                self._torque_limit,
                self._velocity_limit,
                (PEAK_OVER_MEAN * distance / max_speed, "tip speed"),
            )

    def roll(self, q: np.ndarray, angle: float, max_rate: float) -> MovePlan:
        """The duration of a roll by ``angle`` [rad] about the shaft from joints ``q``; ``max_rate`` [rad/s]."""
        with self._lock:
            path = roll_path(self._kinematics, np.asarray(q, float), float(angle))
            return move_duration(
                path,
                self._dynamics,
                self._torque_limit,
                self._velocity_limit,
                (PEAK_OVER_MEAN * abs(float(angle)) / max_rate, "roll speed"),
            )
