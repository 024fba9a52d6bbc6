"""One simulation loop for the browser app, the CLI and the tests alike.

A :class:`Simulation` composes the plant, a reference source, a controller, the
supervisor hooks and the metrics. Each :meth:`Simulation.step` is one control
period: measure, look up the reference, compute the torque, let the hooks check
it, step the plant, update the metrics.
"""

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from telemanip.controllers.base import Controller
from telemanip.errors import ConfigurationError, PlantDivergenceError
from telemanip.model.signals import JointReference, Measurement
from telemanip.model.trocar import TrocarKinematics
from telemanip.sim.metrics import MetricsAccumulator, RunMetrics
from telemanip.sim.plant import Plant
from telemanip.sim.reference import ReferenceSource


class TorqueHook(Protocol):
    """A supervisor stage between controller and plant: returns the torque to apply [N m]."""

    def __call__(self, measurement: Measurement, reference: JointReference, tau: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class Snapshot:
    """State of the simulation at one instant, for a user interface.

    Attributes:
        t: simulated time [s].
        q: true joint angles [rad].
        qd: true joint velocities [rad/s].
        q_reference: reference joint angles [rad].
        tip: true tip position, trocar frame [m].
        tip_reference: desired tip position, trocar frame [m].
        tip_error: distance between the two [m].
        rcm_error: distance of the trocar point from the shaft line [m].
        tau: torque applied in the last step [N m].
        saturated: joints whose torque was clipped in the last step.
        controller: name of the active law.
        signals: the law's internal signals.
    """

    t: float
    q: np.ndarray
    qd: np.ndarray
    q_reference: np.ndarray
    tip: np.ndarray
    tip_reference: np.ndarray
    tip_error: float
    rcm_error: float
    tau: np.ndarray
    saturated: np.ndarray
    controller: str
    signals: dict


class Simulation:
    """Plant + reference + controller + supervisor hooks + metrics.

    Args:
        plant: the true robot and its integrator.
        controller: the control law (swappable with :meth:`set_controller`).
        reference: the joint reference source.
        kinematics: trocar kinematics of the nominal robot (for tip and RCM metrics).
        hooks: supervisor stages applied in order to the controller's torque.
    """

    def __init__(
        self,
        plant: Plant,
        controller: Controller,
        reference: ReferenceSource,
        kinematics: TrocarKinematics,
        hooks: Sequence[TorqueHook] = (),
    ) -> None:
        self.plant = plant
        self.controller = controller
        self.reference = reference
        self.kinematics = kinematics
        self.hooks = list(hooks)
        self.metrics = MetricsAccumulator(kinematics)
        self._wall_time = 0.0
        self._blend_pending = False
        self._blend_offset: np.ndarray | None = None
        self._blend_decay = 0.0

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return self.plant.config.dt

    @property
    def t(self) -> float:
        """Simulated time [s]."""
        return self.plant.t

    def set_controller(self, controller: Controller, blend_time: float = 0.0) -> None:
        """Swap the law while running; the plant and the new law's own state are kept.

        Args:
            controller: the new law.
            blend_time: with 0 the torque may jump by the two laws' difference at that instant.
                With T > 0 (bumpless transfer) that difference is added to the new law's
                torque and decays as exp(-t / T), so the applied torque is continuous [s].
        """
        if controller.model.nq != self.plant.robot.nq:
            raise ConfigurationError(
                f"the new controller's model has {controller.model.nq} joints, the robot {self.plant.robot.nq}"
            )
        if not (np.isfinite(blend_time) and blend_time >= 0.0):
            raise ConfigurationError(f"blend time {blend_time!r} s must be >= 0")
        if controller is not self.controller and blend_time > 0.0:
            self._blend_pending = True
            self._blend_decay = math.exp(-self.dt / blend_time)
        self.controller = controller

    def step(self) -> None:
        """One control period."""
        k = self.plant.steps
        measurement = self.plant.measure()
        reference = self.reference.at(k)
        tau = self.controller(measurement, reference)
        if self._blend_pending or self._blend_offset is not None:
            tau = self._blended(tau)
        for hook in self.hooks:
            tau = hook(measurement, reference, tau)
        if not math.isfinite(tau.sum()):
            j = int(np.argmax(~np.isfinite(tau)))
            raise PlantDivergenceError(
                f"controller {self.controller.name} commanded {float(tau[j])!r} N m at joint {j + 1}, "
                f"t = {self.plant.t:.4f} s; the plant was not stepped"
            )
        applied = self.plant.step(tau)
        self.metrics.update(self.plant.q, self.reference.at(k + 1), applied, self.plant.last_saturated_any)

    def _blended(self, tau: np.ndarray) -> np.ndarray:
        """Bumpless transfer: the new law's torque plus the decaying difference to the old one's."""
        if self._blend_pending:
            self._blend_pending = False
            self._blend_offset = self.plant.last_torque - tau if self.plant.steps else None
        if self._blend_offset is None:
            return tau
        tau = tau + self._blend_offset
        self._blend_offset = self._blend_offset * self._blend_decay
        if np.abs(self._blend_offset).max() < 1e-6:
            self._blend_offset = None
        return tau

    def run(
        self,
        duration: float,
        progress: Callable[[str], None] | None = None,
        observer: Callable[["Simulation"], None] | None = None,
        observe_every: int = 10,
    ) -> RunMetrics:
        """Run for ``duration`` seconds of simulated time as fast as possible.

        Args:
            duration: simulated time to run [s].
            progress: called with a one-line status now and then (about every 2 s of wall time).
            observer: called with the simulation after every ``observe_every``-th step
                (and once before the first), e.g. to record a trace for plots.
            observe_every: steps between observer calls.

        Returns:
            The metrics of everything run so far.
        """
        if not (np.isfinite(duration) and duration > 0.0):
            raise ConfigurationError(f"duration {duration!r} s must be positive")
        steps = int(round(duration / self.dt))
        start_step = self.plant.steps
        last_report = time.perf_counter()

        def preparing(fraction: float) -> None:
            nonlocal last_report
            now = time.perf_counter()
            if progress is not None and now - last_report > 2.0:
                last_report = now
                progress(f"solving the joint reference through the trocar: {100 * fraction:3.0f} %")

        self.reference.prepare(start_step + steps, preparing)  # refuses an unreachable scenario before it runs
        if observe_every < 1:
            raise ConfigurationError(f"observe_every {observe_every!r} must be >= 1")
        if observer is not None:
            observer(self)
        start = time.perf_counter()
        last_report = start
        for i in range(steps):
            self.step()
            if observer is not None and (i + 1) % observe_every == 0:
                observer(self)
            if progress is not None and (i & 255) == 0:
                now = time.perf_counter()
                if now - last_report > 2.0:
                    last_report = now
                    progress(f"t = {self.plant.t:6.2f} / {(start_step + steps) * self.dt:.2f} s")
        self._wall_time += time.perf_counter() - start
        return self.summary()

    def summary(self) -> RunMetrics:
        """Metrics of everything run so far."""
        return self.metrics.summary(self.metrics.steps * self.dt, self._wall_time)

    def snapshot(self) -> Snapshot:
        """The current state for display."""
        reference = self.reference.at(self.plant.steps)
        tip, rcm = self.metrics.tip_and_rcm(self.plant.q)
        return Snapshot(
            t=self.plant.t,
            q=self.plant.q.copy(),
            qd=self.plant.v.copy(),
            q_reference=reference.q.copy(),
            tip=tip,
            tip_reference=reference.tip.copy(),
            tip_error=float(np.linalg.norm(tip - reference.tip)),
            rcm_error=rcm,
            tau=self.plant.last_torque.copy(),
            saturated=self.plant.last_saturated.copy(),
            controller=self.controller.name,
            signals=dict(self.controller.signals),
        )
