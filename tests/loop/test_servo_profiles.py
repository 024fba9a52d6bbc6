"""Servo-loop profiles: the ideal one is the loop before it existed, to the rounding of its steps."""

import json
from pathlib import Path

import numpy as np
import pytest

from telemanip.sim.servo import ServoConfig
from telemanip.studies.experiment import ExperimentConfig, build_simulation

REFERENCE = json.loads((Path(__file__).parents[1] / "data" / "ideal_profile_reference.json").read_text())


#: Scale of the quantities each figure is computed from, by its unit: joint angles (|q| < pi rad),
#: positions in the world (the arm's reach, about 1 m = 1000 mm) and torques (the drives' largest
#: limit, 162 N m on joint 2). Counts (``steps``, ``saturated_fraction``) are exact on any machine.
STATE_SCALE = {"rad": np.pi, "mm": 1000.0, "Nm": 162.0}

#: Rounding a step may differ by between two x86-64 machines, in units in the last place of the
#: state (u = 1.1e-16): the arithmetic is the same but for the order of a few sums inside OpenBLAS
#: and pinocchio, which CPUs choose differently.
ULPS_PER_STEP = 4


def across_machines(key: str, steps: int) -> float:
    """Absolute bound on the difference of figure ``key`` between machines, in its own unit.

    Each step perturbs the state by at most ULPS_PER_STEP u of its scale; summed over every step,
    taking no credit for the loop's damping (which forgets them), the figures move by at most
    steps x ULPS_PER_STEP x u x scale: for 2000 steps 2.8e-12 rad, 8.9e-10 mm and 1.4e-10 N m.
    The errors are small beside the state (1e-4 rad beside 1 rad), so the bound is absolute, not
    relative to the figure. Seen: 5.6e-16 rad (2.5 u of an angle) between an Intel machine with
    AVX-512 and an AMD EPYC with AVX2.
    """
    unit = key.rsplit("_", 1)[-1]
    if unit not in STATE_SCALE:
        return 0.0
    return steps * ULPS_PER_STEP * (np.finfo(float).eps / 2) * STATE_SCALE[unit]


@pytest.mark.parametrize("law", sorted(REFERENCE["runs"]))
def test_the_ideal_profile_with_the_old_gains_gives_its_pinned_figures_to_the_rounding_of_its_steps(law):
    run = REFERENCE["runs"][law]
    config = ExperimentConfig(
        controller=law, gains=run["gains"], duration=run["duration_s"], servo=ServoConfig("ideal")
    )
    metrics = build_simulation(config).run(config.duration).to_dict()
    steps = metrics["steps"]
    # the pinned figures of this code, and those of the loop before the servo loop existed
    # (commit 62e7781: true velocity, torque at once, pinocchio's LOCAL ABA), to the same bound
    for pinned in ("metrics", "metrics_62e7781"):
        for key, expected in run[pinned].items():
            np.testing.assert_allclose(
                metrics[key], expected, rtol=0.0, atol=across_machines(key, steps), err_msg=f"{pinned} {key}"
            )


def test_the_realistic_profile_is_the_default_and_the_controller_side_reads_encoder_counts_only():
    simulation = build_simulation(ExperimentConfig(controller="afsmc_ctc", duration=0.2))
    assert simulation.servo.config.profile == "realistic" and simulation.plant.config.substeps == 4
    assert simulation.estimator is not None and simulation.controller.estimator is simulation.estimator
    quantum = simulation.plant.robot.drive.encoder_resolution
    readings = []
    update = simulation.estimator.update

    def recorded(t, q):
        readings.append(q)
        return update(t, q)

    simulation.estimator.update = recorded
    simulation.run(0.2)
    counts = np.array(readings) / quantum
    assert len(readings) == 200
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
