"""Memory of a live session over two minutes of simulated random master motion.

    python tools/soak_session.py [--seconds 120]

Runs a :class:`TeleopSession` (afsmc_ctc, realistic loop) in this process, the master moving
as a wandering hand at 50 Hz (the soak of tests/engine/test_session.py, which checks that it
never faults), and prints the resident memory after 20 s, after 60 s and at the end, and the
growth over the last part [MB]. What growth there is comes in the first seconds (caches,
allocator pools); a per-step leak shows as steady growth: 100 bytes a step is 6 MB a minute.
"""

import argparse
import gc
import os

import numpy as np

from telemanip.engine.session import TeleopSession


def resident_bytes() -> int:
    """This process's resident memory [bytes]."""
    with open("/proc/self/statm") as stream:
        return int(stream.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def main() -> None:
    """Run the soak and print the memory figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=int, default=120, help="simulated seconds (default 120)")
    args = parser.parse_args()
    session = TeleopSession(controller="afsmc_ctc")
    rng = np.random.default_rng(2026)
    home = session.handle_position.copy()
    position, velocity = home.copy(), np.zeros(3)
    marks = {20, 60, args.seconds - 1}
    usage = {}
    for second in range(args.seconds):
        for _ in range(50):  # master updates at 50 Hz, 20 control steps apart
            velocity = 0.9 * velocity + rng.normal(scale=0.02, size=3)  # m/s
            position = home + np.clip(position + 0.02 * velocity - home, -0.15, 0.15)
            session.move_handle(position)
            session.advance(20)
        if second in marks:
            gc.collect()
            usage[second] = resident_bytes()
            print(f"after {second + 1:4d} s simulated: resident {usage[second] / 1e6:8.1f} MB", flush=True)
    first, last = sorted(usage)[1 if len(usage) > 2 else 0], max(usage)
    print(f"growth from {first + 1} s to {last + 1} s: {(usage[last] - usage[first]) / 1e6:+.2f} MB")


if __name__ == "__main__":
    main()
