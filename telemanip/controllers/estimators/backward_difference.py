"""Backward difference of the encoder angles through a first-order low-pass.

    v_raw(k) = (q(k) - q(k-1)) / T,      v(k) = v(k-1) + alpha (v_raw(k) - v(k-1)),
    alpha = 1 - exp(-2 pi f_c T)

the discretised RC filter at cutoff f_c. Its output lags the true velocity by about
1 / (2 pi f_c) + T / 2. On a constant velocity with white position noise of variance
sigma^2 (the usual model of quantisation, sigma^2 = quantum^2 / 12) the output
variance is sigma^2 alpha^2 / T^2 * 2 / (2 - alpha): the filter's impulse response to
the differenced noise has squared sum 2 / (2 - alpha).
"""

import numpy as np

from telemanip.controllers.estimators.base import EstimatorParameter, VelocityEstimator
from telemanip.model.signals import Measurement


class BackwardDifference(VelocityEstimator):
    """Filtered backward difference; the angles pass through unchanged."""

    name = "backward_difference"
    params_spec = (EstimatorParameter("cutoff_hz", 50.0, 0.1, 5000.0, "Hz", "low-pass cutoff of the difference"),)

    def reset(self) -> None:
        self._alpha = 1.0 - np.exp(-2.0 * np.pi * self.params["cutoff_hz"] * self.dt)
        self._q_previous: np.ndarray | None = None
        self._v: np.ndarray | None = None

    def update(self, t: float, q_measured: np.ndarray) -> Measurement:
        if self._q_previous is None:
            self._v = np.zeros_like(q_measured)
        else:
            raw = (q_measured - self._q_previous) / self.dt
            self._v = self._v + self._alpha * (raw - self._v)
        self._q_previous = q_measured
        return Measurement(t, q_measured, self._v)
