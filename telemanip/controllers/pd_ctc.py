"""PD computed-torque control (paper eq. 9): tau = M_hat (qdd_d + Kv e_dot + Kp e) + N_hat."""

import numpy as np

from telemanip.controllers.base import ComputedTorqueController, Gain
from telemanip.plant import Measurement
from telemanip.trocar import JointReference

#: Natural frequency of the default error dynamics [rad/s]: about 1/150 of the
#: 1 kHz control rate in rad/s, so the discrete loop behaves like the continuous one.
DEFAULT_BANDWIDTH = 40.0


class PDComputedTorque(ComputedTorqueController):
    """PD computed torque: with an exact model the error obeys e'' + Kv e' + Kp e = 0.

    Defaults place both error poles at -40 rad/s (critical damping).
    """

    name = "pd_ctc"
    gains_spec = (
        Gain("Kp", DEFAULT_BANDWIDTH**2, 0.0, 1e6, "1/s^2", "position gain of the error dynamics"),
        Gain("Kv", 2.0 * DEFAULT_BANDWIDTH, 0.0, 1e4, "1/s", "velocity gain of the error dynamics"),
    )

    def __call__(self, measurement: Measurement, reference: JointReference) -> np.ndarray:
        e = reference.q - measurement.q
        e_dot = reference.qd - measurement.qd
        qdd_command = reference.qdd + self.gains["Kv"] * e_dot + self.gains["Kp"] * e
        return self.computed_torque(measurement.q, measurement.qd, qdd_command)
