"""The closed loop for N trials in lockstep: batched plant, batched law, batched metrics.

One :meth:`BatchSimulation.step` is one control period of every trial: the servo's
measurement, the references, the law on (6, N) arrays, the servo's command path, one
plant step (``abaInParallel``), the metrics' buffers. It is :class:`~telemanip.loop.
simulation.Simulation`'s step, column by column, without supervisor hooks or law
switching (batches are for studies, not the live app).

The seam for the servo loop is :class:`BatchServo`: ``measure`` turns the plant's state
into what the laws see (encoders, velocity estimators) and ``command`` turns the laws'
torques into what the plant receives (delay, current loop). :class:`IdealServo` passes
both through, the ideal profile of the single loop today.
"""

import math
import time
from typing import Protocol

import numpy as np

from telemanip.controllers.batch_laws import BatchLaw
from telemanip.errors import ConfigurationError, PlantDivergenceError
from telemanip.model.batch_signals import BatchMeasurement
from telemanip.sim.batch_kinematics import BatchTipKinematics
from telemanip.sim.batch_metrics import BatchMetricsAccumulator
from telemanip.sim.batch_plant import BatchPlant
from telemanip.sim.batch_reference import BatchReference
from telemanip.sim.metrics import RunMetrics


class BatchServo(Protocol):
    """What lies between the laws and the plant, for every trial of a batch."""

    def reset(self) -> None:
        """Forget internal state (delay lines, filters, estimators)."""

    def measure(self, plant: BatchPlant) -> BatchMeasurement:
        """What the laws see of the plant this control period."""

    def command(self, tau: np.ndarray) -> np.ndarray:
        """(6, N) torques the plant receives for the laws' (6, N) commands [N m]."""


class IdealServo:
    """The ideal profile: the laws see the plant's sensors, the plant gets the laws' torques."""

    def reset(self) -> None:
        """Nothing to forget."""

    def measure(self, plant: BatchPlant) -> BatchMeasurement:
        return plant.measure()

    def command(self, tau: np.ndarray) -> np.ndarray:
        return tau


class BatchSimulation:
    """Batched plant + references + law + servo + metrics.

    Args:
        plant: the N plants.
        law: the batched law (one column of gains per trial).
        reference: the N references.
        kinematics: vectorised tip kinematics of the nominal robot (for the metrics).
        servo: the stages between law and plant; :class:`IdealServo` if None.
    """

    def __init__(
        self,
        plant: BatchPlant,
        law: BatchLaw,
        reference: BatchReference,
        kinematics: BatchTipKinematics,
        servo: BatchServo | None = None,
    ) -> None:
        if not (law.size == plant.size == reference.size):
            raise ConfigurationError(
                f"batch sizes differ: plant {plant.size}, law {law.size}, reference {reference.size} trials"
            )
        self.plant = plant
        self.law = law
        self.reference = reference
        self.servo = servo if servo is not None else IdealServo()
        self.metrics = BatchMetricsAccumulator(kinematics, plant.size)
        self._wall_time = 0.0

    @property
    def size(self) -> int:
        """Trials in the batch."""
        return self.plant.size

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return self.plant.configs[0].dt

    def step(self) -> None:
        """One control period of every trial."""
        k = self.plant.steps
        measurement = self.servo.measure(self.plant)
        tau = self.servo.command(self.law(measurement, self.reference.at(k)))
        if not math.isfinite(tau.sum()):
            j, n = np.unravel_index(int(np.argmax(~np.isfinite(tau.T))), tau.shape, order="F")
            raise PlantDivergenceError(
                f"controller {self.law.name} commanded {float(tau[j, n])!r} N m at joint {j + 1} of trial {n}, "
                f"t = {self.plant.t:.4f} s; the plant was not stepped"
            )
        applied = self.plant.step(tau)
        self.metrics.update(self.plant.q, self.reference.at(k + 1), applied, self.plant.last_saturated_any)

    def run(self, duration: float) -> list[RunMetrics]:
        """Run every trial for ``duration`` seconds of simulated time as fast as possible.

        Returns:
            The metrics of each trial (each given an equal share of the wall time).
        """
        if not (np.isfinite(duration) and duration > 0.0):
            raise ConfigurationError(f"duration {duration!r} s must be positive")
        steps = int(round(duration / self.dt))
        self.reference.prepare(self.plant.steps + steps)
        start = time.perf_counter()
        step = self.step
        for _ in range(steps):
            step()
        self._wall_time += time.perf_counter() - start
        return self.summary()

    def summary(self) -> list[RunMetrics]:
        """Metrics of everything run so far, one per trial."""
        return self.metrics.summary(self.metrics.steps * self.dt, self._wall_time)
