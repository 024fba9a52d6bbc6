"""One simulation loop for the browser app, the CLI, the tests and batches of trials alike.

A :class:`Simulation` composes the plant behind its servo loop, a reference source,
a controller, the supervisor hooks and the metrics. Each :meth:`Simulation.step` is
one control period: read the encoders and estimate the velocity (or, in the ideal
loop, read the true state), look up the reference, compute the torque, let the hooks
check it, send it through the servo loop to the plant, update the metrics.

The same loop runs N trials in lockstep: a plant, a law, a reference table and an
estimator of N trials ((6, N) arrays, one column per trial), built by
:meth:`Simulation.batch` from N single simulations, each trial to the last bit its
single run. A batch has no supervisor hooks and no snapshot (batches are for studies,
not the live app).

The loop owns the velocity estimator, not the law: it feeds the estimator the torque
actually commanded (after the hooks and saturation), and keeps it across a law
switch so that the new law starts from a converged estimate. The active law can read
the estimator's state through ``controller.estimator``.
"""

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from telemanip.controllers import batch_controller
from telemanip.controllers.base import Controller
from telemanip.controllers.estimators import VelocityEstimator, make_estimator
from telemanip.errors import ConfigurationError, PlantDivergenceError
from telemanip.loop.progress import SimulatedTimeProgress
from telemanip.model.dynamics import Dynamics
from telemanip.model.signals import JointReference, Measurement
from telemanip.model.trocar_kinematics import TrocarKinematics
from telemanip.sim.metrics import MetricsAccumulator, RunMetrics
from telemanip.sim.plant import Plant
from telemanip.sim.reference import ReferenceSource, ReferenceTable
from telemanip.sim.servo import ServoConfig, ServoLoop
from telemanip.sim.trial_columns import first_bad, of_trial


def make_servo(plant: Plant, config: ServoConfig, controller: Controller) -> tuple[ServoLoop, VelocityEstimator | None]:
    """The servo loop around ``plant`` and the velocity estimator the controller side runs.

    Args:
        plant: the true robot, built with the resolved config's sub-steps.
        config: the servo settings; None fields resolve to the profile's values, and the
            estimator to the law's default (``controller.default_estimator``).
        controller: the law (its nominal model and control period build the estimator).

    Returns:
        The servo loop and the estimator, or None where the loop reads the true velocity.

    Raises:
        ConfigurationError: an unknown estimator or a bad parameter.
    """
    law_default = controller.default_estimator
    resolved = config.resolved(plant.robot.drive, law_default)
    servo = ServoLoop(plant, resolved)
    if resolved.velocity_estimator == "none":
        if resolved.estimator_params:
            raise ConfigurationError(
                f"estimator parameters {dict(resolved.estimator_params)!r} given, but no velocity estimator runs"
            )
        return servo, None
    params = dict(controller.default_estimator_params) if resolved.velocity_estimator == law_default else {}
    params.update(dict(resolved.estimator_params))
    estimator = make_estimator(
        resolved.velocity_estimator, controller.model, controller.dt, resolved.delay_steps, **params
    )
    servo.config = replace(resolved, estimator_params=tuple(sorted(estimator.params.items())))  # every value used
    return servo, estimator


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
    """Plant + reference + controller + supervisor hooks + metrics, for one trial or N in lockstep.

    Args:
        plant: the true robot and its integrator (of one trial, or of N).
        controller: the control law (swappable with :meth:`set_controller`), of as many trials.
        reference: the joint reference source; for a batch a :class:`ReferenceTable` of N trials.
        kinematics: trocar kinematics of the nominal robot (for tip and RCM metrics).
        hooks: supervisor stages applied in order to the controller's torque (one trial only).
        servo: the servo loop around ``plant``; None: the ideal loop (true state, torque at once).
        estimator: the velocity estimator the controller side runs on the encoder angles;
            None: the controller reads the plant's (true or noisy) velocity.
    """

    def __init__(
        self,
        plant: Plant,
        controller: Controller,
        reference: ReferenceSource,
        kinematics: TrocarKinematics,
        hooks: Sequence[TorqueHook] = (),
        servo: ServoLoop | None = None,
        estimator: VelocityEstimator | None = None,
    ) -> None:
        trials = plant.trials
        if controller.trials != trials:
            raise ConfigurationError(
                f"the law {controller.name} runs {controller.trials or 1} trial(s), the plant {trials or 1}: "
                "build the law with trials=N for a batch"
            )
        size = 1 if trials is None else trials
        if trials is not None and getattr(reference, "size", None) != size:
            raise ConfigurationError(f"a batch of {size} trials needs a ReferenceTable of {size}, got {reference!r}")
        if trials is not None and hooks:
            raise ConfigurationError("supervisor hooks act on one trial; a batch runs without them")
        self.servo = servo or ServoLoop.ideal(plant)
        if self.servo.plant is not plant:
            raise ConfigurationError("the servo loop drives another plant than the simulation's")
        self.trials = trials
        self.estimator = estimator
        self.controller = controller
        controller.estimator = estimator
        self.reference = reference
        self.kinematics = kinematics
        self.hooks = list(hooks)
        self.metrics = MetricsAccumulator(kinematics, trials)
        self._wall_time = 0.0
        self._blend_pending = False
        self._blend_offset: np.ndarray | None = None
        self._blend_decay = 0.0
        self._last_command = np.zeros(plant.shape)
        #: the measurement the law saw in the last step (encoder angles, estimated velocity), None before it
        self.last_measurement = None

    @classmethod
    def batch(cls, simulations: Sequence["Simulation"], threads: int = 1) -> "Simulation":
        """One simulation running N single ones in lockstep, each trial configured as its single run.

        The trials' plant configurations, controllers (with their gains), references and
        estimator parameters go into the batch's plant, law, reference table and estimator,
        around one servo loop. The law and the estimator share the nominal dynamics.

        Args:
            simulations: single simulations that have not run yet, of one law, one true robot,
                one servo loop (estimator parameters may differ) and one control period.
            threads: pinocchio threads (1: one core).

        Raises:
            ConfigurationError: no simulations, a batch or hooks among them, or ones that cannot share a batch.
        """
        singles = list(simulations)
        if not singles:
            raise ConfigurationError("a batch needs at least one simulation")
        first = singles[0]
        for n, single in enumerate(singles):
            if single.trials is not None or single.hooks:
                raise ConfigurationError(f"simulation {n} is a batch or has supervisor hooks; a batch joins plain runs")
            if single.plant.steps:
                raise ConfigurationError(f"simulation {n} has run {single.plant.steps} steps; a batch starts at t = 0")
            if replace(single.servo.config, estimator_params=()) != replace(first.servo.config, estimator_params=()):
                raise ConfigurationError(f"simulation {n} has another servo loop than simulation 0")
            if type(single.estimator) is not type(first.estimator):
                raise ConfigurationError(f"simulation {n} runs another velocity estimator than simulation 0")
        nominal = first.controller.model
        trials = len(singles)
        dynamics = Dynamics(nominal, trials, threads)
        reference = ReferenceTable([s.reference for s in singles])
        plant = Plant.batch([s.plant for s in singles], threads=threads)
        law = batch_controller([s.controller for s in singles], dynamics)
        servo_config = first.servo.config
        servo = ServoLoop(plant, replace(servo_config, estimator_params=()))
        estimator = None
        if first.estimator is not None:
            params = {}
            for name in first.estimator.params:
                values = np.array([s.estimator.params[name] for s in singles])
                params[name] = float(values[0]) if np.all(values == values[0]) else values
            estimator = make_estimator(
                servo_config.velocity_estimator, nominal, first.dt, servo_config.delay_steps, dynamics.aba, **params
            )
        return cls(plant, law, reference, first.kinematics, servo=servo, estimator=estimator)

    @property
    def plant(self) -> Plant:
        """The true robot behind the servo loop."""
        return self.servo.plant

    def set_servo(self, servo: ServoLoop, estimator: VelocityEstimator | None) -> None:
        """Put a new servo loop (and its plant) and estimator in place, e.g. after new plant settings.

        The old estimator is kept when the new one is of the same kind, so the estimate stays continuous.
        """
        if (
            estimator is not None
            and type(estimator) is type(self.estimator)
            and estimator.params == self.estimator.params
        ):
            estimator = self.estimator
        self.servo = servo
        self.estimator = estimator
        self.controller.estimator = estimator

    def restart(self) -> None:
        """The plant was reset: empty the servo loop's delay and lag and restart the estimator."""
        self.servo.reset()
        if self.estimator is not None:
            self.estimator.reset()

    @property
    def last_command(self) -> np.ndarray:
        """The torque the servo loop applied in the last step [N m]."""
        return self._last_command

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
        controller.estimator = self.estimator

    def step(self) -> None:
        """One control period."""
        plant = self.servo.plant
        k = plant.steps
        if self.estimator is None:
            measurement = plant.measure()
        else:
            measurement = self.estimator.update(plant.t, self.servo.angles())
        self.last_measurement = measurement  # what the law saw this step (the API's measured_js)
        reference = self.reference.at(k)
        tau = self.controller(measurement, reference)
        if self._blend_pending or self._blend_offset is not None:
            tau = self._blended(tau)
        for hook in self.hooks:
            tau = hook(measurement, reference, tau)
        if not math.isfinite(np.add.reduce(tau, axis=None)):  # any NaN or inf spoils the sum
            j, n = first_bad(~np.isfinite(tau), plant.trials)
            raise PlantDivergenceError(
                f"controller {self.controller.name} commanded {float(tau[j] if n is None else tau[j, n])!r} N m "
                f"at joint {j + 1}{of_trial(n)}, t = {plant.t:.4f} s; the plant was not stepped",
                trial=n,
            )
        applied = self.servo.step(tau)
        self._last_command = applied
        if self.estimator is not None:
            compensation = self.controller.compensation
            self.estimator.commanded(applied if compensation is None else applied - compensation)
        self.metrics.update(plant.q, self.reference.at(k + 1), applied, self.servo.last_saturated_any)

    def _blended(self, tau: np.ndarray) -> np.ndarray:
        """Bumpless transfer: the new law's torque plus the decaying difference to the old one's."""
        if self._blend_pending:
            self._blend_pending = False
            self._blend_offset = self._last_command - tau if self.plant.steps else None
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
    ) -> RunMetrics | list[RunMetrics]:
        """Run for ``duration`` seconds of simulated time as fast as possible.

        Args:
            duration: simulated time to run [s].
            progress: called with a one-line status now and then (every 2 s of wall time: the
                simulated time and the share done, :class:`SimulatedTimeProgress`).
            observer: called with the simulation after every ``observe_every``-th step
                (and once before the first), e.g. to record a trace for plots.
            observe_every: steps between observer calls.

        Returns:
            The metrics of everything run so far (:meth:`summary`).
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
        report = SimulatedTimeProgress(progress, (start_step + steps) * self.dt, self.plant.t)
        for i in range(steps):
            self.step()
            if observer is not None and (i + 1) % observe_every == 0:
                observer(self)
            if progress is not None and (i & 255) == 0:
                report(self.plant.t)
        self._wall_time += time.perf_counter() - start
        return self.summary()

    def summary(self) -> RunMetrics | list[RunMetrics]:
        """Metrics of everything run so far: one trial's, or a list of one per trial for a batch
        (each trial given an equal share of the wall time)."""
        return self.metrics.summary(self.metrics.steps * self.dt, self._wall_time)

    def snapshot(self) -> Snapshot:
        """The current state for display (one trial only)."""
        if self.trials is not None:
            raise ConfigurationError(f"a snapshot shows one trial; this simulation runs {self.trials}")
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
            saturated=self.servo.last_saturated.copy(),
            controller=self.controller.name,
            signals=dict(self.controller.signals),
        )
