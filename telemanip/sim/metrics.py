"""Metrics of a run: joint, tip and trocar (RCM) errors, torque use and chattering."""

import math
from dataclasses import asdict, dataclass

import numpy as np

from telemanip.model.signals import JointReference
from telemanip.model.trocar import TrocarKinematics


def fold_torque_chunk(accumulator, n: int) -> int:
    """Add a chunk of ``n`` buffered torques to the accumulator's torque sums, keep the last two.

    Shared by :class:`MetricsAccumulator` and the batched one: ``accumulator._torques`` holds two
    carried-over rows and then the chunk along axis 0 (rows of (6,) or (6, N)); its
    ``_tau_sq_sum``, ``_dtau_abs_sum`` and ``_ripple_abs_sum`` grow in place.

    Returns:
        How many rows are carried into the next chunk (at most 2).
    """
    torques, carried = accumulator._torques, accumulator._carried
    fresh = torques[2 : n + 2]
    accumulator._tau_sq_sum += (fresh * fresh).sum(axis=0)
    # each new step's dtau needs one torque before it, its d2tau two: windows that count every
    # difference exactly once across chunk boundaries
    one_back = torques[2 - min(carried, 1) : n + 2]
    if len(one_back) > 1:
        accumulator._dtau_abs_sum += np.abs(np.diff(one_back, axis=0)).sum(axis=0)
    two_back = torques[2 - carried : n + 2]
    if len(two_back) > 2:
        accumulator._ripple_abs_sum += np.abs(np.diff(two_back, n=2, axis=0)).sum(axis=0)
    torques[:2] = torques[n : n + 2]
    return min(2, carried + n)


@dataclass(frozen=True)
class RunMetrics:
    """Summary of a run. Joint errors are the paper's Table 1 (mean and max |e| per joint).

    Attributes:
        joint_error_mean_rad: mean |q_d - q| per joint [rad].
        joint_error_max_rad: max |q_d - q| per joint [rad].
        tip_error_rms_mm: RMS distance of the tip from its target [mm].
        tip_error_max_mm: largest distance of the tip from its target [mm].
        rcm_error_rms_mm: RMS distance of the trocar point from the shaft line [mm].
        rcm_error_max_mm: largest such distance [mm].
        torque_rms_Nm: RMS applied torque per joint [N m].
        chattering_Nm: mean |tau(k) - tau(k-1)| over steps and joints [N m].
        chattering_per_joint_Nm: the same per joint [N m].
        torque_ripple_Nm: mean |tau(k) - 2 tau(k-1) + tau(k-2)| over steps and joints [N m]:
            the high-frequency part of the torque alone (a smooth torque change, however
            fast, is nearly linear over two steps; switching is not).
        saturated_fraction: fraction of steps in which any joint torque was clipped.
        steps: control steps run.
        sim_time_s: simulated time [s].
        wall_time_s: wall-clock time of the run [s].
        real_time_factor: simulated time over wall time.
    """

    joint_error_mean_rad: list[float]
    joint_error_max_rad: list[float]
    tip_error_rms_mm: float
    tip_error_max_mm: float
    rcm_error_rms_mm: float
    rcm_error_max_mm: float
    torque_rms_Nm: list[float]
    chattering_Nm: float
    chattering_per_joint_Nm: list[float]
    torque_ripple_Nm: float
    saturated_fraction: float
    steps: int
    sim_time_s: float
    wall_time_s: float
    real_time_factor: float

    def to_dict(self) -> dict:
        """Plain JSON-ready dictionary."""
        return asdict(self)


#: Steps buffered before the per-joint sums are folded in (one numpy pass per chunk, not per step).
CHUNK = 256


class MetricsAccumulator:
    """Running sums and maxima, updated once per control step at a few microseconds a step.

    The tip and RCM errors are computed every step (they are scalars). The per-joint
    quantities (|e|, tau^2, |dtau|, |d2tau|) are buffered for :data:`CHUNK` steps and
    reduced together, which costs a few numpy calls per chunk instead of a dozen per step.

    Args:
        kinematics: trocar kinematics (for the tip and RCM errors of the true joints).
    """

    def __init__(self, kinematics: TrocarKinematics) -> None:
        self._kinematics = kinematics
        self._data = kinematics.robot.model.createData()  # own workspace: snapshots may come from the UI thread
        self._errors = np.empty((CHUNK, 6))
        self._torques = np.empty((CHUNK + 2, 6))  # two leading rows carry the previous chunk's last torques
        self.reset()

    def reset(self) -> None:
        """Forget everything accumulated."""
        self.steps = 0
        self._abs_error_sum = np.zeros(6)
        self._abs_error_max = np.zeros(6)
        self._tip_sq_sum = 0.0
        self._tip_max = 0.0
        self._rcm_sq_sum = 0.0
        self._rcm_max = 0.0
        self._tau_sq_sum = np.zeros(6)
        self._dtau_abs_sum = np.zeros(6)
        self._ripple_abs_sum = np.zeros(6)
        self._fill = 0
        self._carried = 0  # valid torque rows carried in front of the buffer (0, 1 or 2)
        self._saturated_steps = 0
        self.last_tip_error = 0.0
        self.last_rcm_error = 0.0
        self.last_tip = np.zeros(3)

    def tip_and_rcm(self, q: np.ndarray) -> tuple[np.ndarray, float]:
        """Tip position in the trocar frame [m] and RCM error [m] at joints ``q``."""
        return self._kinematics.tip_and_rcm(q, self._data)

    def update(self, q: np.ndarray, reference: JointReference, tau: np.ndarray, saturated: bool) -> None:
        """Add one step.

        Args:
            q: true joint angles after the step [rad].
            reference: the reference at the same instant.
            tau: torque applied during the step [N m].
            saturated: whether any joint torque was clipped.
        """
        i = self._fill
        np.subtract(reference.q, q, out=self._errors[i])
        self._torques[i + 2] = tau
        tip, rcm = self._kinematics.tip_and_rcm(q, self._data)
        d = tip - reference.tip
        tip_error = math.sqrt(d @ d)
        self.last_tip, self.last_tip_error, self.last_rcm_error = tip, tip_error, rcm
        self._tip_sq_sum += tip_error * tip_error
        if tip_error > self._tip_max:
            self._tip_max = tip_error
        self._rcm_sq_sum += rcm * rcm
        if rcm > self._rcm_max:
            self._rcm_max = rcm
        if saturated:
            self._saturated_steps += 1
        self.steps += 1
        self._fill = i + 1
        if self._fill == CHUNK:
            self._fold()

    def _fold(self) -> None:
        """Reduce the buffered steps into the per-joint sums and maxima."""
        n = self._fill
        if n == 0:
            return
        errors = np.abs(self._errors[:n])
        self._abs_error_sum += errors.sum(axis=0)
        np.maximum(self._abs_error_max, errors.max(axis=0), out=self._abs_error_max)
        self._carried = fold_torque_chunk(self, n)
        self._fill = 0

    def summary(self, sim_time: float, wall_time: float) -> RunMetrics:
        """The metrics so far.

        Args:
            sim_time: simulated time covered [s].
            wall_time: wall-clock time it took [s].
        """
        self._fold()
        n = max(self.steps, 1)
        chattering = self._dtau_abs_sum / max(self.steps - 1, 1)
        return RunMetrics(
            joint_error_mean_rad=(self._abs_error_sum / n).tolist(),
            joint_error_max_rad=self._abs_error_max.tolist(),
            tip_error_rms_mm=1e3 * float(np.sqrt(self._tip_sq_sum / n)),
            tip_error_max_mm=1e3 * self._tip_max,
            rcm_error_rms_mm=1e3 * float(np.sqrt(self._rcm_sq_sum / n)),
            rcm_error_max_mm=1e3 * self._rcm_max,
            torque_rms_Nm=np.sqrt(self._tau_sq_sum / n).tolist(),
            chattering_Nm=float(chattering.mean()),
            chattering_per_joint_Nm=chattering.tolist(),
            torque_ripple_Nm=float(self._ripple_abs_sum.mean() / max(self.steps - 2, 1)),
            saturated_fraction=self._saturated_steps / n,
            steps=self.steps,
            sim_time_s=sim_time,
            wall_time_s=wall_time,
            real_time_factor=sim_time / wall_time if wall_time > 0.0 else float("inf"),
        )
