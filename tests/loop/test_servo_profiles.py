"""Servo-loop profiles: the ideal one is the loop before it existed, number for number (but the ABA's rounding)."""

import json
from pathlib import Path

import numpy as np
import pytest

from telemanip.sim.servo import ServoConfig
from telemanip.studies.experiment import ExperimentConfig, build_simulation

REFERENCE = json.loads((Path(__file__).parents[1] / "data" / "ideal_profile_reference.json").read_text())


@pytest.mark.parametrize("law", sorted(REFERENCE["runs"]))
def test_the_ideal_profile_with_the_old_gains_gives_its_pinned_figures_exactly_and_the_old_ones_to_1e_12(law):
    run = REFERENCE["runs"][law]
    config = ExperimentConfig(
        controller=law, gains=run["gains"], duration=run["duration_s"], servo=ServoConfig("ideal")
    )
    metrics = build_simulation(config).run(config.duration).to_dict()
    for key, expected in run["metrics"].items():
        assert metrics[key] == expected, key
    # and the loop before the servo loop existed (commit 62e7781): the same figures but for the
    # rounding of pinocchio's ABA, LOCAL convention then and WORLD now (~1e-15 relative a step)
    for key, expected in run["metrics_62e7781"].items():
        np.testing.assert_allclose(metrics[key], expected, rtol=1e-12, atol=0.0, err_msg=key)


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
