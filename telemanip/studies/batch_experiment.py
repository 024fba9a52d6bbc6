"""Batches of experiments: which runs can share a batch, and how to build and run one.

A batch shares one true robot (pinocchio's ``ModelPool`` holds a model per thread, not
per trial), one law, the plant's integration settings and the duration. Inside a batch
the circles, the seeds of noise and disturbance, the sensor models, the disturbances
and the gains may all differ.

:func:`build_batch_simulation` builds each trial with :func:`build_simulation` (so a
batched trial is configured exactly as its single run) and joins them: the trials'
plant configurations, controllers and references go into the batched plant, law and
reference.

Note that :class:`ExperimentConfig` draws the true robot from ``seed`` as well as the
noise: with ``uncertainty > 0`` every seed is its own robot, so a seed sweep only
batches at ``uncertainty = 0``, or once the robot draw gets a seed of its own.
"""

from collections.abc import Sequence

from telemanip.controllers.batch_laws import batch_law
from telemanip.errors import ConfigurationError
from telemanip.loop.batch_simulation import BatchServo, BatchSimulation
from telemanip.model.batch_dynamics import BatchDynamics
from telemanip.sim.batch_kinematics import BatchTipKinematics
from telemanip.sim.batch_plant import BatchPlant
from telemanip.sim.batch_reference import BatchReference
from telemanip.sim.metrics import RunMetrics
from telemanip.studies.experiment import ExperimentConfig, build_simulation


def robot_key(config: ExperimentConfig) -> tuple:
    """What fixes the true robot: uncertainty, its draw's seed (irrelevant at 0) and the payload [kg]."""
    return (config.uncertainty, config.seed if config.uncertainty > 0.0 else None, config.payload_mass)


def batch_key(config: ExperimentConfig) -> tuple:
    """What every trial of a batch must share: law, true robot, servo loop, integration settings, duration [s]."""
    return (
        config.controller,
        robot_key(config),
        config.dt,
        config.servo,
        config.integrator,
        config.friction,
        config.duration,
    )


def reference_key(config: ExperimentConfig) -> tuple:
    """What fixes the joint reference: the scenario, its geometry or path file, and the control period [s]."""
    if config.scenario == "path":
        return ("path", config.path, config.dt)
    return ("circle", config.radius, config.period, config.depth, config.dt)


def group_into_batches(configs: Sequence[ExperimentConfig], max_size: int = 64) -> list[list[int]]:
    """Split runs into batches that can run in lockstep.

    Args:
        configs: the runs, e.g. a sweep's grid.
        max_size: most trials per batch.

    Returns:
        Lists of indices into ``configs``: every run in exactly one list, each list sharing
        :func:`batch_key` and at most ``max_size`` long, in order of first appearance.
    """
    if not (isinstance(max_size, int) and max_size >= 1):
        raise ConfigurationError(f"batch size {max_size!r} must be a positive integer")
    groups: dict[tuple, list[int]] = {}
    for index, config in enumerate(configs):
        groups.setdefault(batch_key(config), []).append(index)
    return [members[i : i + max_size] for members in groups.values() for i in range(0, len(members), max_size)]


def build_batch_simulation(
    configs: Sequence[ExperimentConfig],
    references: dict | None = None,
    servo: BatchServo | None = None,
    threads: int = 1,
) -> BatchSimulation:
    """One batched simulation of runs that share a :func:`batch_key`.

    Args:
        configs: the runs of the batch.
        references: cache of solved joint references by :func:`reference_key`, filled as it goes.
        servo: the stages between laws and plant; the ideal profile if None.
        threads: pinocchio threads (1: one core).

    Raises:
        ConfigurationError: no runs, or runs that cannot share a batch.
    """
    configs = list(configs)
    if not configs:
        raise ConfigurationError("a batch needs at least one run")
    key = batch_key(configs[0])
    for n, config in enumerate(configs):
        if batch_key(config) != key:
            raise ConfigurationError(
                f"run {n} ({config.controller}, uncertainty {config.uncertainty}, seed {config.seed}) cannot share "
                f"a batch with run 0 ({configs[0].controller}, uncertainty {configs[0].uncertainty}, "
                f"seed {configs[0].seed}): different law, true robot, integration or duration"
            )
    if servo is None and configs[0].servo.profile != "ideal":
        # the batched servo stages (quantiser, estimators, delay, current loop) are not built yet
        raise ConfigurationError(
            f"the batched loop runs the ideal servo profile only, not {configs[0].servo.profile!r}: "
            "run these trials one by one, or set servo=ServoConfig('ideal')"
        )
    references = {} if references is None else references
    singles = []
    for config in configs:
        simulation = build_simulation(config, references.get(reference_key(config)))
        references[reference_key(config)] = simulation.reference
        singles.append(simulation)
    first = singles[0]
    nominal, true_robot = first.controller.model, first.plant.robot
    reference = BatchReference([s.reference for s in singles])
    plant = BatchPlant(true_robot, [s.plant.config for s in singles], reference.initial_q, threads=threads)
    law = batch_law([s.controller for s in singles], BatchDynamics(nominal, threads))
    return BatchSimulation(plant, law, reference, BatchTipKinematics(nominal, first.kinematics.trocar), servo)


def run_batch(configs: Sequence[ExperimentConfig], references: dict | None = None) -> list[RunMetrics]:
    """Run a batch of runs (sharing a :func:`batch_key`) and return each run's metrics."""
    simulation = build_batch_simulation(configs, references)
    return simulation.run(configs[0].duration)


def run_all(
    configs: Sequence[ExperimentConfig], max_size: int = 64, references: dict | None = None
) -> list[RunMetrics]:
    """Run any list of runs in batches (:func:`group_into_batches`); metrics in the order of ``configs``."""
    references = {} if references is None else references
    results: list[RunMetrics | None] = [None] * len(configs)
    for members in group_into_batches(configs, max_size):
        for index, metrics in zip(members, run_batch([configs[i] for i in members], references), strict=True):
            results[index] = metrics
    return results  # type: ignore[return-value]
