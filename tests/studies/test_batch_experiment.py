"""Grouping runs into batches, and batched experiments equal to their single runs."""

import pytest
from metrics_equality import assert_same_metrics

from telemanip.errors import ConfigurationError
from telemanip.sim.servo import ServoConfig
from telemanip.studies.batch_experiment import batch_key, build_batch_simulation, group_into_batches, run_all
from telemanip.studies.experiment import ExperimentConfig, build_simulation

IDEAL = ServoConfig("ideal")  # the batched loop runs the ideal servo profile only


def test_grouping_keeps_a_true_robot_and_a_law_per_batch():
    configs = [
        ExperimentConfig(controller=law, uncertainty=u, seed=seed, radius=radius, gains=gains, servo=IDEAL)
        for law in ("pd_ctc", "afsmc_ctc")
        for u in (0.0, 0.2)
        for seed in range(3)
        for radius, gains in ((0.02, {}), (0.015, {"K_D": 100.0}))
    ]
    batches = group_into_batches(configs, max_size=4)
    assert sorted(i for batch in batches for i in batch) == list(range(len(configs)))
    for batch in batches:
        assert 1 <= len(batch) <= 4
        assert len({batch_key(configs[i]) for i in batch}) == 1
        assert batch == sorted(batch)
    # at uncertainty 0 every seed is the same robot: 3 seeds x 2 circles = 6 runs in batches of 4 and 2;
    # at 0.2 each seed is its own robot: 3 batches of the 2 circles
    sizes = [len(b) for b in batches]
    assert sizes == [4, 2, 2, 2, 2] * 2
    assert configs[batches[0][0]].uncertainty == 0.0 and {configs[i].seed for i in batches[0]} == {0, 1}


def test_grouping_an_empty_list_gives_no_batches_and_a_bad_size_is_refused():
    assert group_into_batches([]) == []
    with pytest.raises(ConfigurationError, match="batch size 0"):
        group_into_batches([ExperimentConfig()], max_size=0)


def test_runs_that_cannot_share_a_batch_are_refused():
    with pytest.raises(ConfigurationError, match="cannot share a batch"):
        build_batch_simulation([ExperimentConfig(seed=1, servo=IDEAL), ExperimentConfig(seed=2, servo=IDEAL)])


def test_a_realistic_servo_batch_is_refused_with_the_profile_named():
    with pytest.raises(ConfigurationError, match="ideal servo profile only, not 'realistic'"):
        build_batch_simulation([ExperimentConfig(), ExperimentConfig()])


def test_batched_experiments_equal_their_single_runs():
    """Seeds, sensor noise, disturbance, circle and gains vary inside the batches."""
    configs = [
        ExperimentConfig(controller="afsmc_ctc", uncertainty=0.0, seed=0, duration=1.2, servo=IDEAL),
        ExperimentConfig(controller="afsmc_ctc", uncertainty=0.0, seed=1, duration=1.2, servo=IDEAL, sensor_noise=True),
        ExperimentConfig(
            controller="afsmc_ctc", uncertainty=0.0, seed=2, duration=1.2, servo=IDEAL, disturbance="noise"
        ),
        ExperimentConfig(controller="afsmc_ctc", uncertainty=0.0, seed=3, duration=1.2, servo=IDEAL, radius=0.015),
        ExperimentConfig(
            controller="smc_ctc", uncertainty=0.2, seed=4, duration=1.2, servo=IDEAL, gains={"K_D": 300.0}
        ),
        ExperimentConfig(
            controller="smc_ctc", uncertainty=0.2, seed=4, duration=1.2, servo=IDEAL, disturbance_amplitude=(9,) * 6
        ),
    ]
    batched = run_all(configs, max_size=3)
    for n, (config, metrics) in enumerate(zip(configs, batched, strict=True)):
        single = build_simulation(config).run(config.duration)
        assert_same_metrics(metrics, single, label=f"run {n}")
