"""Metrics of a run: joint, tip and trocar (RCM) errors, torque use and chattering."""

from dataclasses import asdict, dataclass

import numpy as np

from telemanip.trocar import JointReference, TrocarKinematics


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


class MetricsAccumulator:
    """Running sums and maxima, updated once per control step at a few microseconds a step.

    Args:
        kinematics: trocar kinematics (for the tip and RCM errors of the true joints).
    """

    def __init__(self, kinematics: TrocarKinematics) -> None:
        self._kinematics = kinematics
        self._data = kinematics.robot.model.createData()  # own workspace: snapshots may come from the UI thread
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
        self._previous_tau: np.ndarray | None = None
        self._previous_dtau: np.ndarray | None = None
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
        abs_error = np.abs(reference.q - q)
        self._abs_error_sum += abs_error
        np.maximum(self._abs_error_max, abs_error, out=self._abs_error_max)
        tip, rcm = self.tip_and_rcm(q)
        d = tip - reference.tip
        tip_error = float(np.sqrt(d @ d))
        self.last_tip, self.last_tip_error, self.last_rcm_error = tip, tip_error, rcm
        self._tip_sq_sum += tip_error * tip_error
        self._tip_max = max(self._tip_max, tip_error)
        self._rcm_sq_sum += rcm * rcm
        self._rcm_max = max(self._rcm_max, rcm)
        self._tau_sq_sum += tau * tau
        if self._previous_tau is not None:
            dtau = tau - self._previous_tau
            self._dtau_abs_sum += np.abs(dtau)
            if self._previous_dtau is not None:
                self._ripple_abs_sum += np.abs(dtau - self._previous_dtau)
            self._previous_dtau = dtau
        self._previous_tau = tau
        self._saturated_steps += bool(saturated)
        self.steps += 1

    def summary(self, sim_time: float, wall_time: float) -> RunMetrics:
        """The metrics so far.

        Args:
            sim_time: simulated time covered [s].
            wall_time: wall-clock time it took [s].
        """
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
