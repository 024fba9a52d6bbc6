"""A model-based velocity observer: the nominal dynamics driven by the commanded torque, corrected by the encoders.

Per joint the observer carries angle q, velocity v and a lumped unmodelled
acceleration d (friction, mass mismatch, disturbance: what the nominal model lacks),
an extended-state observer. Each control period T it predicts with the nominal
forward dynamics a = M_hat^-1 (tau - N_hat) (``pin.aba``) under the torque that acted
over the period (the command of d samples before, the servo's delay):

    q- = q + T v + T^2 / 2 (a + d),   v- = v + T (a + d),   d- = d

and corrects with the encoder angle y: x = x- + l (y - q-). The gain l places the
three poles of the error dynamics (I - l H) F at exp(-omega_o T), a critically damped
observer of bandwidth omega_o; it comes from Ackermann's formula on the pair
(F, H F). On the exact model, the exact torque and no noise the error decays to the
discretisation error of the plant's integrator; with white angle noise of variance
sigma^2 the estimate's covariance P solves P = A P A^T + sigma^2 l l^T, A = (I - l H) F.

M_hat d is the controller's estimate of the unmodelled torque; laws may read it from
:attr:`ModelObserver.signals` (``unmodelled_acceleration``).
"""

from collections import deque
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from telemanip.controllers.estimators.base import EstimatorParameter, VelocityEstimator
from telemanip.controllers.tuning import OBSERVER_BANDWIDTH
from telemanip.model.robot import ABA_CONVENTION, Robot
from telemanip.model.signals import Measurement


def observer_gain(omega: "float | np.ndarray", dt: float) -> np.ndarray:
    """Correction gain l (3,) placing the poles of (I - l H) F at exp(-omega dt) (triple).

    Args:
        omega: observer bandwidth [rad/s]; an (N,) array gives the (3, N) gains of N trials.
        dt: sample period [s].
    """
    if np.ndim(omega) == 1:
        return np.stack([observer_gain(float(w), dt) for w in omega], axis=-1)
    F = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    C = F[:1]  # H F with H = [1, 0, 0]: the prediction's angle
    observability = np.vstack([C, C @ F, C @ F @ F])
    p = np.exp(-omega * dt)
    identity = np.eye(3)
    characteristic = (F - p * identity) @ (F - p * identity) @ (F - p * identity)
    return characteristic @ np.linalg.solve(observability, np.array([0.0, 0.0, 1.0]))


class ModelObserver(VelocityEstimator):
    """Extended-state observer on the nominal model and the commanded torque.

    Args:
        model: nominal model.
        dt: control period [s].
        torque_delay: the servo's delay [samples].
        dynamics: forward dynamics (q, v, tau) -> acceleration; None: ``pin.aba`` on the model.
            A batch of N trials passes the nominal model's batched ABA, on (6, N) columns.
        **params: ``bandwidth`` [rad/s] (an (N,) array: one per trial of a batch).
    """

    name = "observer"
    params_spec = (
        EstimatorParameter("bandwidth", OBSERVER_BANDWIDTH, 1.0, 3000.0, "rad/s", "observer bandwidth (triple pole)"),
    )

    def __init__(
        self,
        model: Robot,
        dt: float,
        torque_delay: int = 0,
        dynamics: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray] | None = None,
        **params: float,
    ) -> None:
        self._data = model.model.createData()
        self._dynamics = dynamics or (
            lambda q, v, tau: pin.aba(model.model, self._data, q, v, tau, convention=ABA_CONVENTION)
        )
        super().__init__(model, dt, torque_delay, **params)

    def reset(self) -> None:
        self._gain = observer_gain(self.params["bandwidth"], self.dt)
        self._torques: deque[np.ndarray] = deque(maxlen=self.torque_delay + 1)
        self._q: np.ndarray | None = None
        self._v: np.ndarray | None = None
        self._d: np.ndarray | None = None

    def commanded(self, tau: np.ndarray) -> None:
        if not self._torques:  # the arm was held by this torque before: fill the delay
            self._torques.extend([tau] * self.torque_delay)
        self._torques.append(tau)

    def update(self, t: float, q_measured: np.ndarray) -> Measurement:
        if self._q is None or not self._torques:
            self._q, self._v, self._d = q_measured.copy(), np.zeros_like(q_measured), np.zeros_like(q_measured)
            return Measurement(t, self._q, self._v)
        T = self.dt
        # the torque that acted over the last period: the one commanded d samples before it
        acceleration = self._dynamics(self._q, self._v, self._torques[0]) + self._d
        q_predicted = self._q + T * self._v + (0.5 * T * T) * acceleration
        v_predicted = self._v + T * acceleration
        innovation = q_measured - q_predicted
        l0, l1, l2 = self._gain
        self._q = q_predicted + l0 * innovation
        self._v = v_predicted + l1 * innovation
        self._d = self._d + l2 * innovation
        return Measurement(t, self._q, self._v)

    @property
    def disturbance(self) -> np.ndarray | None:
        return self._d

    @property
    def signals(self) -> dict[str, np.ndarray]:
        if self._d is None:
            return {}
        return {"unmodelled_acceleration": self._d.copy()}
