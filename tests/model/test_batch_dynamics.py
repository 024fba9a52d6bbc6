"""Batched rnea, aba and gravity equal pinocchio's single-state algorithms column by column."""

import numpy as np
import pinocchio as pin
import pytest

from telemanip.errors import ConfigurationError
from telemanip.model.batch_dynamics import BatchDynamics, column_major
from telemanip.model.robot import ABA_CONVENTION


@pytest.mark.parametrize("size", [1, 7])
def test_batched_dynamics_equal_the_single_algorithms(robot, rng, size):
    batch = BatchDynamics(robot)
    q = np.asfortranarray(rng.uniform(robot.joint_lower[:, None], robot.joint_upper[:, None], (6, size)))
    v = np.asfortranarray(rng.normal(size=(6, size)))
    a = np.asfortranarray(rng.normal(size=(6, size)))
    tau = batch.rnea(q, v, a)
    acc = batch.aba(q, v, tau)
    gravity = batch.gravity(q)
    out = column_major((6, size))
    assert batch.rnea(q, v, a, out=out) is out
    data = robot.model.createData()
    assert tau.shape == acc.shape == gravity.shape == (6, size)
    for n in range(size):
        np.testing.assert_array_equal(tau[:, n], pin.rnea(robot.model, data, q[:, n], v[:, n], a[:, n]))
        np.testing.assert_array_equal(out[:, n], tau[:, n])
        # the WORLD convention of abaInParallel: the same bits (pin.aba's default, LOCAL, differs by ~1e-15)
        single = pin.aba(robot.model, data, q[:, n], v[:, n], tau[:, n], convention=ABA_CONVENTION)
        np.testing.assert_array_equal(acc[:, n], single)
        np.testing.assert_allclose(acc[:, n], a[:, n], rtol=0, atol=1e-9)  # aba inverts rnea
        np.testing.assert_allclose(gravity[:, n], robot.gravity(q[:, n]), rtol=0, atol=1e-12)


def test_a_bad_thread_count_is_refused(robot):
    with pytest.raises(ConfigurationError, match="threads 0"):
        BatchDynamics(robot, threads=0)
