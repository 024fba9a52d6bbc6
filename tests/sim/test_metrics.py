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


def test_tip_and_rcm_rms_and_max_match_a_direct_computation(robot, kinematics, rng):
    """The tip error against its target and the trocar point's distance from the shaft line, computed
    here from the tip frame and the trocar pose (the RCM as |(o - tip) x z|, not the code's projection)."""
    trocar = kinematics.trocar
    q0 = kinematics.home()
    metrics = MetricsAccumulator(kinematics)
    tip_errors, rcm_errors = [], []
    for _ in range(2 * CHUNK + 5):
        q = q0 + rng.normal(scale=0.02, size=6)  # [rad] mm-scale tip and RCM errors
        target = kinematics.tip_position(q0) + rng.normal(scale=2e-3, size=3)  # [m]
        metrics.update(q, JointReference(q0, np.zeros(6), np.zeros(6), target), np.zeros(6), saturated=False)
        pose = robot.frame_pose(q, "tip")
        tip_errors.append(np.linalg.norm(trocar.to_trocar(pose[:3, 3]) - target))
        rcm_errors.append(np.linalg.norm(np.cross(trocar.origin - pose[:3, 3], pose[:3, 2])))
    m = metrics.summary(1.0, 1.0)
    tip, rcm = 1e3 * np.array(tip_errors), 1e3 * np.array(rcm_errors)  # [mm]
    assert rcm.min() > 0.1 and tip.min() > 0.01  # errors well above rounding: the check is relative
    # the two computations round differently by a few ulp of the 0.1-1 m positions (1e-16 m)
    # on errors of at least 1e-5 m: relative 1e-11, so 1e-9
    assert m.tip_error_rms_mm == pytest.approx(np.sqrt(np.mean(tip**2)), rel=1e-9)
    assert m.tip_error_max_mm == pytest.approx(tip.max(), rel=1e-9)
    assert m.rcm_error_rms_mm == pytest.approx(np.sqrt(np.mean(rcm**2)), rel=1e-9)
    assert m.rcm_error_max_mm == pytest.approx(rcm.max(), rel=1e-9)
