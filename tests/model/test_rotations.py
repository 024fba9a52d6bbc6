"""Quaternions of rotation matrices: pinocchio's values, the closed-form rotation back, and no leak."""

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


#: Run in a fresh interpreter: in the test process the heap already holds freed memory from
#: earlier tests, where a leak can hide without RSS growing.
_GROWTH_SCRIPT = """
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

from telemanip.model.rotations import quaternion_xyzw


def resident_mib():
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0


rng = np.random.default_rng(3)
rotations = [pin.exp3(rng.uniform(-np.pi, np.pi, 3)) for _ in range(100)]
convert = quaternion_xyzw if sys.argv[1] == "ours" else (lambda r: pin.Quaternion(r).coeffs())
for i in range(20_000):  # warm up the allocator's pools
    convert(rotations[i % 100])
before = resident_mib()
for i in range(200_000):
    convert(rotations[i % 100])
print(resident_mib() - before)
"""


def _growth_mib(which: str) -> float:
    """RSS growth of a fresh interpreter over 200 000 conversions [MiB]."""
    import subprocess
    import sys

    done = subprocess.run(
        [sys.executable, "-c", _GROWTH_SCRIPT, which], capture_output=True, text=True, timeout=120, check=True
    )
    return float(done.stdout.strip())


def test_converting_keeps_no_memory():
    """Our helper: 200 000 conversions leave the resident size as it was (pinocchio's Quaternion
    grew by more than 5 MiB over the same loop when the helper was written: reported, not asserted,
    so an upstream fix does not fail this test)."""
    ours = _growth_mib("ours")
    print(
        f"resident growth over 200 000 conversions: ours {ours:.2f} MiB, pinocchio's {_growth_mib('pinocchio'):.2f} MiB"
    )
    # a leak of a single 32-byte quaternion a call would be 6 MiB; allocator noise is well under 1 MiB
    assert ours < 1.0, ours  # [MiB]
