"""PD plus gravity compensation: tau = Kp e + Kd e_dot + g_hat(q).

The classic model-light baseline: no inertia or Coriolis feedforward, so its error
grows with the reference's acceleration. Gains are in torque units, set by the
shared loop shape (``controllers/tuning.py``) on the nominal inertia at home.
"""

import numpy as np

from telemanip.controllers.base import Controller, Gain
from telemanip.controllers.disturbance_observer import DOB_GAIN, compensate
from telemanip.controllers.tuning import NOMINAL_INERTIA_AT_HOME, pd_gains
from telemanip.model.signals import JointReference, Measurement

_KP, _KV = pd_gains()


def _per_joint(value: float) -> tuple[float, ...]:
    return tuple(float(f"{v:.3g}") for v in value * NOMINAL_INERTIA_AT_HOME)


class PDGravity(Controller):
    """PD on the joint error with the nominal gravity torque added."""

    name = "pd_gravity"
    gains_spec = (
        Gain("Kp", _per_joint(_KP), 0.0, 1e7, "N m/rad", "joint stiffness", low_open=True),
        Gain("Kd", _per_joint(_KV), 0.0, 1e5, "N m s/rad", "joint damping", low_open=True),
        DOB_GAIN,
    )

    def __call__(self, measurement: Measurement, reference: JointReference) -> np.ndarray:
        e = reference.q - measurement.q
        e_dot = reference.qd - measurement.qd
        tau = self.gains["Kp"] * e + self.gains["Kd"] * e_dot + self.gravity(measurement.q)
        return compensate(self, tau, measurement.q)
