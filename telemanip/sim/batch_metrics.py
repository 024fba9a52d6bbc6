"""The metrics of N trials at once: :class:`~telemanip.sim.metrics.RunMetrics` per trial, no loop over trials.

Each step only copies the batch's joints, reference, torques and saturation flags
into chunk buffers (a few numpy calls for all trials). Every :data:`CHUNK` steps the
buffers are reduced together: joint errors, torque sums and differences, and the tip
and RCM errors of all CHUNK x N states in one call of the vectorised kinematics.
The sums are those of :class:`~telemanip.sim.metrics.MetricsAccumulator` (the same
chunk-boundary windows for the torque differences), so each trial's summary equals
its single run's to rounding.
"""

import numpy as np

from telemanip.model.signals import JointReference
from telemanip.sim.batch_kinematics import BatchTipKinematics
from telemanip.sim.metrics import CHUNK, RunMetrics, fold_torque_chunk


class BatchMetricsAccumulator:
    """Running sums and maxima of N trials.

    Args:
        kinematics: vectorised tip kinematics of the nominal robot.
        size: trials in the batch.
    """

    def __init__(self, kinematics: BatchTipKinematics, size: int) -> None:
        self._kinematics = kinematics
        self.size = size
        self._q = np.empty((6, CHUNK, size))
        self._reference_q = np.empty((6, CHUNK, size))
        self._reference_tip = np.empty((3, CHUNK, size))
        self._torques = np.empty((CHUNK + 2, 6, size))  # two leading rows carry the previous chunk's last torques
        self._saturated = np.empty((CHUNK, size), bool)
        self.reset()

    def reset(self) -> None:
        """Forget everything accumulated."""
        n = self.size
        self.steps = 0
        self._abs_error_sum = np.zeros((6, n))
        self._abs_error_max = np.zeros((6, n))
        self._tip_sq_sum = np.zeros(n)
        self._tip_max = np.zeros(n)
        self._rcm_sq_sum = np.zeros(n)
        self._rcm_max = np.zeros(n)
        self._tau_sq_sum = np.zeros((6, n))
        self._dtau_abs_sum = np.zeros((6, n))
        self._ripple_abs_sum = np.zeros((6, n))
        self._saturated_steps = np.zeros(n, int)
        self._fill = 0
        self._carried = 0

    def update(self, q: np.ndarray, reference: JointReference, tau: np.ndarray, saturated: np.ndarray) -> None:
        """Add one step of every trial.

        Args:
            q: (6, N) true joint angles after the step [rad].
            reference: the references at the same instant.
            tau: (6, N) torques applied during the step [N m].
            saturated: (N,) whether any joint torque of the trial was clipped.
        """
        i = self._fill
        self._q[:, i] = q
        self._reference_q[:, i] = reference.q
        self._reference_tip[:, i] = reference.tip
        self._torques[i + 2] = tau
        self._saturated[i] = saturated
        self.steps += 1
        self._fill = i + 1
        if self._fill == CHUNK:
            self._fold()

    def _fold(self) -> None:
        """Reduce the buffered steps of every trial into the per-trial sums and maxima."""
        n = self._fill
        if n == 0:
            return
        q = self._q[:, :n]
        errors = np.abs(self._reference_q[:, :n] - q)
        self._abs_error_sum += errors.sum(axis=1)
        np.maximum(self._abs_error_max, errors.max(axis=1), out=self._abs_error_max)
        tip, rcm = self._kinematics.tip_and_rcm(q.reshape(6, n * self.size))
        d = tip.reshape(3, n, self.size) - self._reference_tip[:, :n]
        tip_sq = (d * d).sum(axis=0)
        rcm = rcm.reshape(n, self.size)
        self._tip_sq_sum += tip_sq.sum(axis=0)
        np.maximum(self._tip_max, np.sqrt(tip_sq.max(axis=0)), out=self._tip_max)
        self._rcm_sq_sum += (rcm * rcm).sum(axis=0)
        np.maximum(self._rcm_max, rcm.max(axis=0), out=self._rcm_max)
        self._saturated_steps += self._saturated[:n].sum(axis=0)
        self._carried = fold_torque_chunk(self, n)
        self._fill = 0

    def summary(self, sim_time: float, wall_time: float) -> list[RunMetrics]:
        """The metrics so far, one :class:`RunMetrics` per trial.

        Args:
            sim_time: simulated time covered [s].
            wall_time: wall-clock time the whole batch took [s]; each trial is given an equal share.
        """
        self._fold()
        steps = max(self.steps, 1)
        share = wall_time / self.size
        chattering = self._dtau_abs_sum / max(self.steps - 1, 1)
        ripple = self._ripple_abs_sum.mean(axis=0) / max(self.steps - 2, 1)
        return [
            RunMetrics(
                joint_error_mean_rad=(self._abs_error_sum[:, n] / steps).tolist(),
                joint_error_max_rad=self._abs_error_max[:, n].tolist(),
                tip_error_rms_mm=1e3 * float(np.sqrt(self._tip_sq_sum[n] / steps)),
                tip_error_max_mm=1e3 * float(self._tip_max[n]),
                rcm_error_rms_mm=1e3 * float(np.sqrt(self._rcm_sq_sum[n] / steps)),
                rcm_error_max_mm=1e3 * float(self._rcm_max[n]),
                torque_rms_Nm=np.sqrt(self._tau_sq_sum[:, n] / steps).tolist(),
                chattering_Nm=float(chattering[:, n].mean()),
                chattering_per_joint_Nm=chattering[:, n].tolist(),
                torque_ripple_Nm=float(ripple[n]),
                saturated_fraction=int(self._saturated_steps[n]) / steps,
                steps=self.steps,
                sim_time_s=sim_time,
                wall_time_s=share,
                real_time_factor=sim_time / share if share > 0.0 else float("inf"),
            )
            for n in range(self.size)
        ]
