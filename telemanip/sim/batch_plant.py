"""N plants in lockstep: one true robot, N states, one ``abaInParallel`` per sub-step.

The physics is :class:`~telemanip.sim.plant.Plant`'s, column by column: zero-order hold
of the command, torque saturation at the drive limits, the disturbance, the drive's
viscous and tanh-smoothed Coulomb friction, spring-damper joint-limit stops,
semi-implicit Euler or RK4 over ``substeps`` sub-steps, and the divergence test.
All trials share the true robot (one uncertainty draw: a ``pin.ModelPool`` holds one
model per thread, not per trial) and the integration settings; each trial has its own
state, disturbance (kind, amplitude, seed, sine phase) and sensor noise (seed, levels,
quantisation), so trial n reproduces the single plant built from ``configs[n]``.

Both plants run pinocchio's ABA in its WORLD convention (``abaInParallel``'s, and
:data:`~telemanip.model.robot.ABA_CONVENTION` in ``pin.aba``), so a trial's state is the
single plant's to the last bit.
"""

import math
from collections.abc import Sequence

import numpy as np

from telemanip.errors import ConfigurationError, PlantDivergenceError
from telemanip.model.batch_dynamics import BatchDynamics
from telemanip.model.robot import Robot
from telemanip.model.signals import Measurement
from telemanip.sim.batch_disturbance import BatchDisturbance
from telemanip.sim.normal_streams import NormalStreams
from telemanip.sim.plant import PlantConfig, integrate_substeps
from telemanip.sim.trial_columns import per_trial

#: PlantConfig fields every trial of a batch must share (they fix the integration, not the trial).
SHARED_FIELDS = (
    "dt",
    "substeps",
    "integrator",
    "friction",
    "friction_smoothing",
    "joint_stops",
    "torque_saturation",
    "runaway_factor",
)


def _column(values: np.ndarray) -> np.ndarray:
    """A per-joint constant as a (6, 1) column that broadcasts over trials."""
    return np.asarray(values, float).reshape(-1, 1).copy()


def friction_smoothing(robot: Robot, config: PlantConfig) -> np.ndarray:
    """Coulomb smoothing speed per joint [rad/s], derived and checked as :class:`Plant` does.

    Raises:
        ConfigurationError: a given smoothing is below the stable minimum for the sub-step.
    """
    drive, h = robot.drive, config.substep
    coulomb_level = np.maximum(drive.coulomb_positive, -drive.coulomb_negative)
    stable = h * coulomb_level / drive.armature
    if config.friction_smoothing is None:
        return np.maximum(stable, 1e-6)
    eps = np.broadcast_to(np.asarray(config.friction_smoothing, float), (6,)).copy()
    if np.any(~np.isfinite(eps)) or np.any(eps < stable):
        j = int(np.argmax(~np.isfinite(eps) | (eps < stable)))
        raise ConfigurationError(
            f"friction_smoothing {eps[j]!r} rad/s at joint {j + 1} is below the stable minimum "
            f"{stable[j]:.3g} rad/s for a {h * 1e3:g} ms step; raise it or add substeps"
        )
    return eps


class BatchPlant:
    """The true robot and N states, integrated together.

    Args:
        robot: the "true" robot every trial shares.
        configs: one plant configuration per trial; the :data:`SHARED_FIELDS` must agree.
        q0: (6, N) initial joint angles [rad].
        v0: (6, N) initial joint velocities [rad/s]; zero if None.
        phases: per-trial phase of a sine disturbance [rad]; the configs' disturbances' own if None.
        threads: pinocchio threads (1: one core).

    Raises:
        ConfigurationError: no trials, shared fields that differ, or a bad initial state.
    """

    def __init__(
        self,
        robot: Robot,
        configs: Sequence[PlantConfig],
        q0: np.ndarray,
        v0: np.ndarray | None = None,
        phases: Sequence[float] | None = None,
        threads: int = 1,
    ) -> None:
        configs = list(configs)
        if not configs:
            raise ConfigurationError("a batch needs at least one trial")
        first = configs[0]
        for n, config in enumerate(configs):
            for name in SHARED_FIELDS:
                if getattr(config, name) != getattr(first, name):
                    raise ConfigurationError(
                        f"trial {n} has {name} = {getattr(config, name)!r}, trial 0 {getattr(first, name)!r}: "
                        f"a batch shares its integration settings"
                    )
        self.robot = robot
        self.configs = configs
        self.size = len(configs)
        self.dynamics = BatchDynamics(robot, threads)
        drive = robot.drive
        h = first.substep
        self._h = h
        self._dt = first.dt
        self._substeps = first.substeps
        self._semi_implicit = first.integrator == "semi_implicit_euler"
        self._friction = first.friction
        self._joint_stops = first.joint_stops
        self._saturate = first.torque_saturation
        self.friction_smoothing = friction_smoothing(robot, first)
        self._eps = per_trial(self.friction_smoothing, self.size)
        self._viscous = per_trial(drive.viscous, self.size)
        self._coulomb_positive = per_trial(drive.coulomb_positive, self.size)
        self._coulomb_negative_level = per_trial(-drive.coulomb_negative, self.size)
        self._stop_stiffness = per_trial(0.25 * drive.armature / h**2, self.size)
        self._stop_damping = per_trial(0.5 * drive.armature / h, self.size)
        self._lower = per_trial(robot.joint_lower, self.size)
        self._upper = per_trial(robot.joint_upper, self.size)
        self._torque_limit = per_trial(drive.torque_limit, self.size)
        self._negative_limit = per_trial(-drive.torque_limit, self.size)
        self._runaway = _column(first.runaway_factor * drive.velocity_limit)
        self._inverse_runaway = 1.0 / self._runaway
        self._runaway_floor = float(self._runaway.min())
        self.disturbance = BatchDisturbance([c.disturbance for c in configs], first.dt, phases)
        sensors = [c.sensor for c in configs]
        self._position_noise = np.array([[s.position_noise for s in sensors]])
        self._velocity_noise = np.array([[s.velocity_noise for s in sensors]])
        self._noisy = bool(np.any(self._position_noise) or np.any(self._velocity_noise))
        self._quantized = np.array([[s.quantize for s in sensors]])
        self._any_quantized = bool(self._quantized.any())
        self._all_quantized = bool(self._quantized.all())
        self._resolution = _column(drive.encoder_resolution)
        self.reset(q0, v0)

    def reset(self, q0: np.ndarray, v0: np.ndarray | None = None) -> None:
        """Put every trial at its column of ``q0`` [rad] with speed ``v0`` [rad/s] and time 0."""
        shape = (6, self.size)
        q0 = np.asfortranarray(np.array(q0, float))
        v0 = np.zeros(shape, order="F") if v0 is None else np.asfortranarray(np.array(v0, float))
        for name, value in (("q0", q0), ("v0", v0)):
            if value.shape != shape or not np.all(np.isfinite(value)):
                raise ConfigurationError(f"batch plant {name} must be {shape} finite numbers, got shape {value.shape}")
        self.q = q0
        self.v = v0
        self.t = 0.0
        self.steps = 0
        self.last_torque = np.zeros(shape, order="F")
        # the flags of a period without clipping, shared read-only rather than allocated every step
        self._none_saturated = np.zeros(shape, bool, order="F")
        self._none_saturated_any = np.zeros(self.size, bool)
        self._none_saturated.flags.writeable = self._none_saturated_any.flags.writeable = False
        self.last_saturated = self._none_saturated
        self.last_saturated_any = self._none_saturated_any
        self.disturbance.reset()
        # each trial's sensor generator draws its angle noise, then its speed noise, every step (Plant.measure)
        sensors = [c.sensor for c in self.configs]
        position = [6 if s.position_noise > 0.0 else 0 for s in sensors]
        velocity = [6 if s.velocity_noise > 0.0 else 0 for s in sensors]
        self._sensor_noise = NormalStreams(
            [np.random.default_rng(c.seed) for c in self.configs],
            [p + v for p, v in zip(position, velocity, strict=True)],
            12,
            offsets=[0 if p else 6 for p in position],
        )

    # ---- dynamics ---------------------------------------------------------------------

    def _acceleration(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """ABA under ``tau`` plus friction and joint stops, per column as ``Plant._acceleration``."""
        if self._friction:
            level = np.where(v > 0.0, self._coulomb_positive, self._coulomb_negative_level)
            friction = self._viscous * v + level * np.tanh(v / self._eps)
        else:
            friction = None
        if self._joint_stops and not ((q < self._upper).all() and (q > self._lower).all()):
            external = -friction if friction is not None else np.zeros(q.shape, order="F")
            penetration = np.maximum(q - self._upper, 0.0) + np.minimum(q - self._lower, 0.0)
            outside = penetration != 0.0
            external -= self._stop_stiffness * penetration + outside * self._stop_damping * v
            return self.dynamics.aba(q, v, tau + external)
        # tau + (-friction) is tau - friction exactly: one negation fewer on the common path
        return self.dynamics.aba(q, v, tau if friction is None else tau - friction)

    def step(self, tau_command: np.ndarray) -> np.ndarray:
        """Advance every trial one control period under its column of commanded torque.

        Args:
            tau_command: (6, N) joint torques from the controllers [N m].

        Returns:
            The (6, N) torques the drives applied, after saturation [N m].

        Raises:
            PlantDivergenceError: a command is not finite (no trial is stepped), or a state
                became non-finite or ran away (named by trial and joint).
        """
        if tau_command.shape != (6, self.size):
            raise ConfigurationError(f"torque batch must be (6, {self.size}), got shape {tau_command.shape}")
        if not math.isfinite(tau_command.sum()):
            j, n = np.unravel_index(int(np.argmax(~np.isfinite(tau_command.T))), (6, self.size), order="F")
            raise PlantDivergenceError(
                f"non-finite torque command {float(tau_command[j, n])!r} at joint {j + 1} of trial {n}, "
                f"t = {self.t:.4f} s; plant not stepped",
                trial=int(n),
            )
        if self._saturate:
            tau = np.minimum(np.maximum(tau_command, self._negative_limit), self._torque_limit)
            self.last_saturated = tau != tau_command
            self.last_saturated_any = self.last_saturated.any(axis=0)
        else:
            tau = tau_command
        self.last_torque = tau
        disturbance = self.disturbance.torque(self.t)
        tau_total = tau if disturbance is None else tau + disturbance
        self._integrate([tau_total] * self._substeps)
        return tau

    def step_substeps(self, torques: np.ndarray) -> np.ndarray:
        """Advance every trial one control period under torques that change at every sub-step.

        The batched :meth:`Plant.step_substeps <telemanip.sim.plant.Plant.step_substeps>`: how
        the servo loop drives the plants through its current loop. No saturation here: the
        servo loop clips the commands before its current loop.

        Args:
            torques: (substeps, 6, N) joint torques the drives deliver, one slab per sub-step [N m].

        Returns:
            Their (6, N) mean over the period [N m].

        Raises:
            PlantDivergenceError: a torque is not finite (no trial is stepped), or a state
                became non-finite or ran away (named by trial and joint).
        """
        if torques.shape != (self._substeps, 6, self.size):
            raise ConfigurationError(
                f"sub-step torques must have shape ({self._substeps}, 6, {self.size}), got {torques.shape}"
            )
        if not math.isfinite(torques.sum()):
            i, j, n = np.argwhere(~np.isfinite(torques))[0]
            raise PlantDivergenceError(
                f"non-finite torque {torques[i, j, n]!r} at joint {j + 1} of trial {n}, t = {self.t:.4f} s; "
                "plant not stepped",
                trial=int(n),
            )
        self.last_torque = torques.mean(axis=0)
        self.last_saturated = self._none_saturated
        self.last_saturated_any = self._none_saturated_any
        disturbance = self.disturbance.torque(self.t)
        if disturbance is not None:
            torques = torques + disturbance
        self._integrate([np.asfortranarray(tau) for tau in torques])  # no copy if the slabs are column-major
        return self.last_torque

    def _integrate(self, tau_totals: list[np.ndarray]) -> None:
        """Integrate one control period, sub-step i under the (6, N) total torques ``tau_totals[i]`` [N m]."""
        q, v = integrate_substeps(self._acceleration, self.q, self.v, self._h, tau_totals, self._semi_implicit)
        self.steps += 1
        self.t = self.steps * self._dt
        # one test catches NaN, inf and runaway speed in every trial (see Plant.step)
        if not (np.abs(v).max() < self._runaway_floor) and not (
            (np.abs(v) * self._inverse_runaway).max() < 1.0 and math.isfinite(q.sum())
        ):
            bad = ~np.isfinite(q) | ~np.isfinite(v) | (np.abs(v) >= self._runaway)
            j, n = np.unravel_index(int(np.argmax(bad.T)), (6, self.size), order="F")
            raise PlantDivergenceError(
                f"plant diverged at joint {j + 1} of trial {n}, t = {self.t:.4f} s: q = {float(q[j, n])!r} rad, "
                f"v = {float(v[j, n])!r} rad/s (runaway above {self._runaway[j, 0]:.3g} rad/s)",
                trial=int(n),
            )
        self.q, self.v = q, v

    @property
    def config(self) -> PlantConfig:
        """Trial 0's configuration, whose :data:`SHARED_FIELDS` (dt, sub-steps, saturation...) every trial has."""
        return self.configs[0]

    def measure(self) -> Measurement:
        """Every trial's sensor reading of its current state (one noise draw per call, as ``Plant.measure``)."""
        q, qd = self.q, self.v
        if self._noisy:
            noise = self._sensor_noise.next()
            q = q + self._position_noise * noise[:6]
            qd = qd + self._velocity_noise * noise[6:]
        if self._any_quantized:
            rounded = np.round(q / self._resolution) * self._resolution
            q = rounded if self._all_quantized else np.where(self._quantized, rounded, q)
        return Measurement(self.t, q, qd)
