"""Quaternions of rotation matrices: pinocchio's values, the closed-form rotation back, and no leak."""

from pathlib import Path

import numpy as np
import pinocchio as pin

from telemanip.model.rotations import quaternion_wxyz, quaternion_xyzw


def _random_rotations(count: int, seed: int = 3) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [pin.exp3(rng.uniform(-np.pi, np.pi, 3)) for _ in range(count)]


def test_the_quaternion_is_pinocchios_and_rebuilds_the_matrix_in_closed_form():
    for rotation in _random_rotations(200):
        x, y, z, w = quaternion_xyzw(rotation)
        np.testing.assert_allclose([x, y, z, w], pin.Quaternion(rotation).coeffs(), atol=1e-15)
        np.testing.assert_allclose(quaternion_wxyz(rotation), [w, x, y, z], atol=0.0)
        v = np.array([x, y, z])
        skew = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
        rebuilt = (w * w - v @ v) * np.eye(3) + 2.0 * np.outer(v, v) + 2.0 * w * skew  # Rodrigues, unit quaternion
        np.testing.assert_allclose(rebuilt, rotation, atol=1e-12)


def _resident_mib() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS in /proc/self/status")


def _growth_mib(convert, rotations, calls: int) -> float:
    for i in range(20_000):  # warm up the allocator's pools
        convert(rotations[i % len(rotations)])
    before = _resident_mib()
    for i in range(calls):
        convert(rotations[i % len(rotations)])
    return _resident_mib() - before


def test_converting_keeps_no_memory_where_pinocchios_quaternion_does():
    rotations = _random_rotations(100)
    ours = _growth_mib(quaternion_xyzw, rotations, 200_000)
    theirs = _growth_mib(lambda r: pin.Quaternion(r).coeffs(), rotations, 200_000)
    assert ours < 1.0, ours  # [MiB]
    # what the helper avoids (if a pinocchio release fixes it, this line says so and can go)
    assert theirs > 5.0, theirs
