"""The seed sweep behind the default gains (controllers/tuning.py): afsmc_ctc over the s-loop bandwidth.

For each omega the law gets lambda = omega / 2, K_D = 2 omega M_jj and Gamma = 2 omega^2 M_jj
(the bandwidth rule), and runs the disturbed comparison condition on three circles x three
seeds, without and with the realistic sensor noise. It prints the worst max tip error,
the worst mean |e| of joints 1-3 as a fraction of the paper's Table 1, and the chattering.

    python tools/tune_gains.py [--omegas 60,100,150,200,300]

The default omega = 150 rad/s (omega dt = 0.15) is where the worst tip error is
well inside 0.25 mm on every circle and seed while the torque ripple with sensor noise
is still a few N m per step; beyond about 300 rad/s the discrete loop starts to ring.
"""

import argparse

import numpy as np

from telemanip.controllers import tuning
from telemanip.studies.experiment import ExperimentConfig, build_simulation

CIRCLES = ((0.020, 4.0, 0.100), (0.030, 3.0, 0.080), (0.010, 6.0, 0.120))
SEEDS = (0, 1, 2)
PAPER = np.array([0.004953, 0.003322, 0.00165])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--omegas", default="60,100,150,200,300", help="s-loop bandwidths to try [rad/s]")
    args = parser.parse_args()
    references = {}
    print(f"{'omega':>8}{'tip max':>10}{'mean e/paper':>14}{'chatter':>10}{'noisy tip':>11}{'noisy chat':>12}")
    print(f"{'[rad/s]':>8}{'[mm]':>10}{'[-]':>14}{'[N m]':>10}{'[mm]':>11}{'[N m]':>12}")
    for omega in (float(x) for x in args.omegas.split(",")):
        gains = {
            "lambda": omega / 2,
            "K_D": list(tuning.damping_gain(omega)),
            "Gamma": list(tuning.adaptation_gain(omega)),
        }
        worst = np.zeros(5)
        for circle in CIRCLES:
            for seed in SEEDS:
                for noisy in (False, True):
                    radius, period, depth = circle
                    config = ExperimentConfig(
                        controller="afsmc_ctc",
                        gains=gains,
                        radius=radius,
                        period=period,
                        depth=depth,
                        seed=seed,
                        sensor_noise=noisy,
                    )
                    simulation = build_simulation(config, references.get(circle))
                    references[circle] = simulation.reference
                    m = simulation.run(config.duration)
                    if noisy:
                        worst[3] = max(worst[3], m.tip_error_max_mm)
                        worst[4] = max(worst[4], m.chattering_Nm)
                    else:
                        worst[0] = max(worst[0], m.tip_error_max_mm)
                        worst[1] = max(worst[1], float(np.max(np.array(m.joint_error_mean_rad[:3]) / PAPER)))
                        worst[2] = max(worst[2], m.chattering_Nm)
        print(
            f"{omega:8.0f}{worst[0]:10.4f}{worst[1]:14.4f}{worst[2]:10.4f}{worst[3]:11.4f}{worst[4]:12.3f}", flush=True
        )


if __name__ == "__main__":
    main()
