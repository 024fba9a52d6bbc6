"""Drive the paper's circle from another process, through the API, and print how well the tip followed it.

Start the engine first (in another terminal)::

    telemanip serve --headless

then run ``python examples/crtk_circle.py``. The script speaks only the API (``telemanip.crtk``,
CRTK names over Zenoh; nothing of the engine is imported): it takes control, moves to the circle's
start with ``move_cp``, streams ``servo_cp`` at 500 Hz along the circle of the paper (radius 20 mm,
4 s a turn, 100 mm deep, its speed ramped up over the first second), reads ``measured_cp`` as it
goes and prints the tip's distance from the circle and from the point last commanded [mm].
"""

import argparse
import math
import statistics
import time

import numpy as np

from telemanip.crtk import Arm

#: The paper's circle: radius [m], period [s], depth below the trocar [m], speed ramp [s].
RADIUS, PERIOD, DEPTH, RAMP = 0.020, 4.0, 0.100, 1.0
#: The stream's rate [Hz].
RATE_HZ = 500.0


def circle_point(t: float) -> np.ndarray:
    """The circle's point at ``t`` [s] from its start, trocar frame [m] (the speed ramps up smoothly)."""
    omega = 2.0 * math.pi / PERIOD
    if t <= 0.0:
        angle = 0.0
    elif t < RAMP:
        x = t / RAMP
        angle = omega * RAMP * (2.5 * x**4 - 3.0 * x**5 + x**6)
    else:
        angle = omega * (t - 0.5 * RAMP)
    return np.array([RADIUS * math.cos(angle), RADIUS * math.sin(angle), DEPTH])


def distance_from_circle(p: np.ndarray) -> float:
    """Distance of a point from the circle [m]."""
    radial = math.hypot(p[0], p[1]) - RADIUS
    return math.hypot(radial, p[2] - DEPTH)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--endpoint", default="tcp/127.0.0.1:7447", help="the engine's API endpoint")
    parser.add_argument("--token", default=None, help="the token `telemanip serve` printed (beyond loopback)")
    parser.add_argument("--seconds", type=float, default=8.0, help="how long to stream the circle [s] (default 8)")
    args = parser.parse_args()

    with Arm("ECM", endpoint=args.endpoint, token=args.token, client_name="crtk_circle") as ecm:
        ecm.take_control()
        print(f"took control of ECM at {args.endpoint}; moving to the circle's start")
        if not ecm.move_cp(circle_point(0.0)).wait(timeout=10.0):
            raise SystemExit("the move to the circle's start did not finish within 10 s")
        path_errors, lags = [], []
        period = 1.0 / RATE_HZ
        start = time.perf_counter()
        next_send = start
        sent = 0
        while (now := time.perf_counter()) - start < args.seconds:
            target = circle_point(now - start)
            ecm.servo_cp(target)
            sent += 1
            if sent % 10 == 0:  # read the tip at 50 Hz, after the ramp
                tip, _ = ecm.measured_cp()
                if now - start > RAMP:
                    path_errors.append(distance_from_circle(tip))
                    lags.append(float(np.linalg.norm(tip - target)))
            next_send += period
            time.sleep(max(0.0, next_send - time.perf_counter()))
        rate = sent / (time.perf_counter() - start)
        refused = ecm.errors()
        ecm.hold()
    kinds = sorted({f"{error['command']} {error['kind']}: {error['reason']}" for error in refused})
    print(f"streamed {sent} servo_cp at {rate:.0f} Hz; {sum(error['count'] for error in refused)} refused")
    for kind in kinds:
        print(f"  refused: {kind}")
    print(
        f"distance from the circle: median {1e3 * statistics.median(path_errors):.3f} mm, "
        f"max {1e3 * max(path_errors):.3f} mm ({len(path_errors)} readings of measured_cp)"
    )
    print(
        f"distance from the last command: median {1e3 * statistics.median(lags):.3f} mm, "
        f"max {1e3 * max(lags):.3f} mm (the pipeline's lag: API, filter, loop)"
    )


if __name__ == "__main__":
    main()
