"""Move both instruments from a program while the autocamera, another program, keeps them in view.

Start the engine and the autocamera first (two terminals)::

    telemanip serve --headless
    telemanip camera auto

then run ``python examples/instruments_and_autocamera.py``. Like every client it speaks only the API
(``telemanip.crtk``): it takes control (the surgeon's: the instruments), carries both tips 40 mm
towards the patient's left and back on a minimum-jerk path, streaming ``PSM1``/``PSM2`` ``servo_cp``
at 100 Hz, opens and closes the jaws, and prints, each second, how far from the picture's centre the
tools' midpoint is [fractions of the half height] as the scope's ``measured_cp`` shows it. The
autocamera holds only the camera's grant: it moves the scope, never the tools. To write your own
camera rule, start from ``telemanip/autocamera/api_client.py``: it is this loop's other half.
"""

import argparse
import math
import time

import numpy as np

from telemanip.crtk import Arm
from telemanip.crtk.messages import rotation_of

#: The 0 deg scope's vertical field of view [deg].
FIELD_OF_VIEW_DEG = 70.0


def off_centre(ecm: Arm, midpoint: np.ndarray) -> float:
    """Distance of ``midpoint`` from the picture's centre [fraction of the half height]."""
    tip, orientation = ecm.measured_cp()
    local = rotation_of(orientation).T @ (midpoint - tip)  # the camera's axes: x right, y down, z the view
    return math.hypot(local[0], local[1]) / (local[2] * math.tan(math.radians(FIELD_OF_VIEW_DEG / 2)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--endpoint", default="tcp/127.0.0.1:7447", help="the engine's API")
    parser.add_argument("--seconds", type=float, default=8.0, help="length of the there-and-back [s]")
    args = parser.parse_args()
    with Arm("ECM", args.endpoint, client_name="two hands") as ecm:
        ecm.take_control()
        right, left = ecm.arm("PSM1"), ecm.arm("PSM2")
        starts = right.measured_cp()[0], left.measured_cp()[0]
        shift = np.array([-0.01, -0.04, 0.005])  # towards the patient's left, a little deeper
        print(f"took control; tools at {np.round(1e3 * starts[0], 1)} and {np.round(1e3 * starts[1], 1)} mm")
        began, worst, last_print = time.monotonic(), 0.0, 0.0
        while (t := time.monotonic() - began) < args.seconds + 3.0:
            s = min(1.0, t / args.seconds)
            there_and_back = math.sin(math.pi * s) ** 2  # 0 -> 1 -> 0, at rest at both ends
            for arm, start in zip((right, left), starts, strict=True):
                arm.servo_cp(start + there_and_back * shift)
                arm.jaw_servo_jp(0.5 * there_and_back)
            midpoint = 0.5 * (right.measured_cp()[0] + left.measured_cp()[0])
            if t > 1.0:  # the camera's first move
                worst = max(worst, off_centre(ecm, midpoint))
            if t - last_print >= 1.0:
                print(f"t {t:4.1f} s: midpoint {off_centre(ecm, midpoint):.2f} of the half height from the centre")
                last_print = t
            time.sleep(0.01)
        print(f"largest distance of the midpoint from the centre: {worst:.2f} of the half height (1 = the edge)")


if __name__ == "__main__":
    main()
