"""The chunked metrics equal the same quantities computed directly over the whole run."""

import numpy as np
import pytest

from telemanip.model.signals import JointReference
from telemanip.sim.metrics import CHUNK, MetricsAccumulator


@pytest.mark.parametrize("steps", [1, 2, 3, CHUNK, CHUNK + 1, 3 * CHUNK + 77])
def test_chunked_sums_match_a_direct_computation(kinematics, rng, steps):
    q0 = kinematics.home()
    metrics = MetricsAccumulator(kinematics)
    errors, torques = [], []
    for k in range(steps):
        q = q0 + rng.normal(scale=1e-3, size=6)
        tau = rng.normal(scale=10.0, size=6)
        reference = JointReference(q0, np.zeros(6), np.zeros(6), kinematics.tip_position(q0))
        metrics.update(q, reference, tau, saturated=(k % 5 == 0))
        errors.append(np.abs(q0 - q))
        torques.append(tau)
        if k == steps // 2:
            metrics.summary(1.0, 1.0)  # a summary mid-run must not disturb the sums
    m = metrics.summary(steps * 1e-3, 1.0)
    e, t = np.array(errors), np.array(torques)
    np.testing.assert_allclose(m.joint_error_mean_rad, e.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(m.joint_error_max_rad, e.max(axis=0), rtol=1e-12)
    np.testing.assert_allclose(m.torque_rms_Nm, np.sqrt((t * t).mean(axis=0)), rtol=1e-12)
    if steps > 1:
        dtau = np.abs(np.diff(t, axis=0))
        np.testing.assert_allclose(m.chattering_per_joint_Nm, dtau.sum(axis=0) / (steps - 1), rtol=1e-12)
    if steps > 2:
        ripple = np.abs(np.diff(t, n=2, axis=0)).sum(axis=0).mean() / (steps - 2)
        assert m.torque_ripple_Nm == pytest.approx(ripple, rel=1e-12)
    assert m.saturated_fraction == pytest.approx(len(range(0, steps, 5)) / steps)
    assert m.steps == steps
