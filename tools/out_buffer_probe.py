"""Do preallocated output buffers (numpy's ``out=``) make the single step's 6-vector arithmetic faster?

The single step does about 50 numpy operations on 6-vectors (joint angles, velocities,
torques). Each returns a new small array; writing into a buffer kept between steps
(``np.add(a, b, out=buffer)``) saves that allocation but passes a keyword argument.
This prints, for the operations the plant and the laws do most (a sum, a clip to the
torque limits, a semi-implicit Euler update), the nanoseconds per call of each form,
min and median of the repeats, and the ratio of the mins.

    python tools/out_buffer_probe.py [--calls 200000] [--repeats 7]
"""

import argparse
import statistics
import timeit
from collections.abc import Callable

import numpy as np


def operations() -> list[tuple[str, Callable[[], np.ndarray], Callable[[], np.ndarray]]]:
    """(what, the form that allocates, the form that writes into a kept buffer), on 6-vectors."""
    rng = np.random.default_rng(0)
    a, b = rng.standard_normal(6), rng.standard_normal(6)
    limit = np.full(6, 0.5)
    negative_limit = -limit
    h = 2.5e-4  # a plant sub-step [s]
    buffer, second = np.empty(6), np.empty(6)
    return [
        ("a + b", lambda: a + b, lambda: np.add(a, b, out=buffer)),
        (
            "clip to the torque limits",
            lambda: np.minimum(np.maximum(a, negative_limit), limit),
            lambda: np.minimum(np.maximum(a, negative_limit, out=buffer), limit, out=buffer),
        ),
        ("v + h * a (Euler)", lambda: b + h * a, lambda: np.add(b, np.multiply(a, h, out=second), out=buffer)),
    ]


def nanoseconds_per_call(operation: Callable[[], np.ndarray], calls: int, repeats: int) -> list[float]:
    """Time of one call [ns], once per repeat."""
    return [timeit.timeit(operation, number=calls) / calls * 1e9 for _ in range(repeats)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=200_000, help="calls per repeat")
    parser.add_argument("--repeats", type=int, default=7, help="repeats of each form")
    args = parser.parse_args()
    if args.calls < 1 or args.repeats < 1:
        parser.error(f"--calls {args.calls} and --repeats {args.repeats} must be >= 1")
    print(f"numpy {np.__version__}, 6-vectors, {args.calls} calls x {args.repeats} repeats, wall time per call")
    print(f"{'operation':28s} {'allocating [ns]':>22s} {'out= buffer [ns]':>22s} {'ratio':>7s}")
    for what, allocating, buffered in operations():
        np.testing.assert_array_equal(allocating(), buffered())  # the same numbers, bit for bit
        fresh = nanoseconds_per_call(allocating, args.calls, args.repeats)
        kept = nanoseconds_per_call(buffered, args.calls, args.repeats)
        print(
            f"{what:28s} {min(fresh):8.0f} (median {statistics.median(fresh):5.0f})"
            f" {min(kept):8.0f} (median {statistics.median(kept):5.0f}) {min(kept) / min(fresh):7.2f}"
        )


if __name__ == "__main__":
    main()
