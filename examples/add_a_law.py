"""Add a control law in one class, then run it on one trial, in a batch, in a sweep and in the app.

The law is computed torque with an integral of the joint error (PID computed torque):

    tau = M_hat (qdd_d + Kv e' + Kp e + Ki z) + N_hat,    z' = e   (z clipped to +-z_max)

It is written once. Built for one trial its arrays are (6,); built for a batch of N trials
(``trials=N``) they are (6, N) with one column of gains per trial, and ``self.rnea`` runs
pinocchio's ``rneaInParallel``. Registering it offers it wherever telemanip takes a law's
name: ``ExperimentConfig(controller=...)``, batches, ``run_sweep``, the CLI and the app.
The processes telemanip starts (the app's engine, a sweep's workers) find it through
``TELEMANIP_LAWS=add_a_law:IntegralComputedTorque`` (set below; a spawned interpreter
starts with this one's sys.path, which holds this folder); a package of yours would declare
an entry point of group ``telemanip.laws`` instead.

On the paper's circle the integral buys little (2.24 mm tip max against 2.27 without it,
2 s): the error there comes from the friction's flip at each reversal, which an integral is
too slow to follow; ``afsmc_ctc`` learns it instead.

Run:  python examples/add_a_law.py            (about 10 s)
      python examples/add_a_law.py --serve    (then open the printed address, pick pid_ctc)
"""

import argparse
import os
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from telemanip.controllers import Gain, register_controller
from telemanip.controllers.base import ComputedTorqueController
from telemanip.controllers.tuning import pd_gains
from telemanip.model.signals import JointReference, Measurement
from telemanip.studies.batches import build_batch_simulation
from telemanip.studies.experiment import ExperimentConfig, build_simulation
from telemanip.studies.sweep import make_grid, run_sweep, summarise

KP, KV = pd_gains()


class IntegralComputedTorque(ComputedTorqueController):
    """PID computed torque: the PD-CTC error dynamics plus an integral that removes a constant bias."""

    name = "pid_ctc"
    gains_spec = (
        Gain("Kp", KP, 0.0, 1e6, "1/s^2", "position gain of the error dynamics", low_open=True),
        Gain("Kv", KV, 0.0, 1e4, "1/s", "velocity gain of the error dynamics", low_open=True),
        Gain("Ki", 2000.0, 0.0, 1e7, "1/s^3", "integral gain"),
        Gain("z_max", 0.01, 0.0, 1.0, "rad s", "anti-windup bound of the error integral"),
    )

    def reset(self) -> None:
        self.integral = self.zeros()  # (6,) or (6, N): the law's state has the law's shape

    def __call__(self, measurement: Measurement, reference: JointReference) -> np.ndarray:
        g = self.gains
        e = reference.q - measurement.q
        e_dot = reference.qd - measurement.qd
        self.integral = np.clip(self.integral + self.dt * e, -g["z_max"], g["z_max"])
        return self.rnea(
            measurement.q, measurement.qd, reference.qdd + g["Kv"] * e_dot + g["Kp"] * e + g["Ki"] * self.integral
        )

    @property
    def signals(self) -> dict[str, np.ndarray]:
        return {"integral": self.integral.copy()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--serve", action="store_true", help="then start the browser app with the law offered")
    parser.add_argument("--duration", type=float, default=2.0, help="simulated time per run [s]")
    args = parser.parse_args()

    register_controller(IntegralComputedTorque)
    # the engine and the sweep's workers import this module by name and register it there too
    os.environ["TELEMANIP_LAWS"] = "add_a_law:IntegralComputedTorque"

    base = ExperimentConfig(controller="pid_ctc", duration=args.duration)  # the realistic servo loop
    single = build_simulation(base).run(base.duration)
    print(f"one trial:   tip max {single.tip_error_max_mm:.3f} mm, RCM max {single.rcm_error_max_mm:.3f} mm")

    # a batch: three integral gains on one true robot, in lockstep
    configs = [replace(base, gains={"Ki": ki}) for ki in (0.0, 2000.0, 8000.0)]
    for config, m in zip(configs, build_batch_simulation(configs).run(base.duration), strict=True):
        print(f"batch trial: Ki {config.gains['Ki']:6.0f} 1/s^3, tip max {m.tip_error_max_mm:.3f} mm")

    # a sweep beside the built-in PD-CTC: two robots, two disturbance seeds, in batches
    trials = make_grid(["pd_ctc", "pid_ctc"], [0.2], [1.0], seeds=2, duration=args.duration, robots=2)
    with tempfile.TemporaryDirectory() as folder:
        run_sweep(trials, Path(folder), workers=1)
        for row in summarise(Path(folder)):
            print(f"sweep:       {row['law']:8s} median tip max {float(row['tip_max_mm_median']):.3f} mm")

    if args.serve:
        from telemanip_app.main import serve

        serve()


if __name__ == "__main__":
    main()
