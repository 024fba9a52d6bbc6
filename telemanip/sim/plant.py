"""The physical plant: the "true" robot integrated under the commanded torque.

Per control period ``dt`` the plant holds the commanded torque (zero-order hold),
saturates it at the drive limits, adds the external disturbance, and integrates
``pin.aba`` over ``substeps`` fixed sub-steps with friction and joint-limit stops.
What the controller gets back is a :class:`Measurement` with optional sensor noise
and encoder quantisation.

Numerical choices, all derived from the sub-step ``h = dt / substeps``:

* Coulomb friction is blended in with ``tanh(v / eps_j)``. Its slope at zero speed,
  ``Fc_j / eps_j``, acts as a damper; explicit integration stays monotone while
  ``h * Fc_j / eps_j <= A_j`` with ``A_j`` the reflected motor inertia (a lower
  bound of the joint's inertia, since M = A + rigid-body part, both positive). The
  default ``eps_j = h * Fc_j / A_j`` is the smallest speed that satisfies it.
* Joint-limit stops are spring-dampers outside the limit with stiffness
  ``0.25 A_j / h^2`` and damping ``0.5 A_j / h``, the stiffest the step tolerates.
"""

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from telemanip.errors import ConfigurationError, PlantDivergenceError
from telemanip.model.robot import ABA_CONVENTION, Robot
from telemanip.model.signals import Measurement
from telemanip.sim.disturbance import Disturbance

INTEGRATORS = ("semi_implicit_euler", "rk4")

# the saturation flags of a period without clipping: one shared read-only array, not one a step
_NONE_SATURATED = np.zeros(6, bool)
_NONE_SATURATED.flags.writeable = False


def integrate_substeps(acceleration, q: np.ndarray, v: np.ndarray, h: float, tau_totals, semi_implicit: bool):
    """Integrate sub-steps of length ``h`` [s], sub-step i under the total torque ``tau_totals[i]`` [N m].

    Shared by :class:`Plant` and the batched plant: ``q``, ``v`` and the torques may be (6,) or
    (6, N) arrays, ``acceleration(q, v, tau)`` returns the same shape.

    Returns:
        The new (q, v): semi-implicit Euler (velocity first) or classic RK4 per sub-step.
    """
    if semi_implicit:
        for tau_total in tau_totals:
            v = v + h * acceleration(q, v, tau_total)
            q = q + h * v
        return q, v
    for tau_total in tau_totals:
        a1 = acceleration(q, v, tau_total)
        q2, v2 = q + 0.5 * h * v, v + 0.5 * h * a1
        a2 = acceleration(q2, v2, tau_total)
        q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * a2
        a3 = acceleration(q3, v3, tau_total)
        q4, v4 = q + h * v3, v + h * a3
        a4 = acceleration(q4, v4, tau_total)
        q = q + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
        v = v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return q, v


@dataclass(frozen=True)
class SensorModel:
    """What the joint sensors add to the true state.

    Attributes:
        position_noise: standard deviation of the angle noise [rad].
        velocity_noise: standard deviation of the speed noise [rad/s].
        quantize: round measured angles to the encoder resolution of the drive data.
    """

    position_noise: float = 0.0
    velocity_noise: float = 0.0
    quantize: bool = False

    def __post_init__(self) -> None:
        for name in ("position_noise", "velocity_noise"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise ConfigurationError(f"sensor {name} {value!r} must be >= 0")

    @classmethod
    def realistic(cls) -> "SensorModel":
        """Encoder quantisation plus noise typical of a tachometer-less drive."""
        return cls(position_noise=2e-5, velocity_noise=2e-3, quantize=True)


@dataclass(frozen=True)
class PlantConfig:
    """Settings of the plant.

    Attributes:
        dt: control period [s].
        substeps: plant integration steps per control period.
        integrator: ``"semi_implicit_euler"`` or ``"rk4"``.
        friction: include viscous and Coulomb friction.
        friction_smoothing: speed over which Coulomb friction switches [rad/s], per joint
            or one for all; None derives the smallest stable one from the step.
        joint_stops: enforce joint limits as stiff spring-damper stops.
        torque_saturation: clip commanded torques to the drive limits.
        runaway_factor: a joint faster than this times its speed limit counts as diverged.
        sensor: the sensor model.
        disturbance: external torque acting on the joints.
        seed: seed of the sensor-noise generator.
    """

    dt: float = 1e-3
    substeps: int = 1
    integrator: str = "semi_implicit_euler"
    friction: bool = True
    friction_smoothing: float | tuple[float, ...] | None = None
    joint_stops: bool = True
    torque_saturation: bool = True
    runaway_factor: float = 2.0
    sensor: SensorModel = field(default_factory=SensorModel)
    disturbance: Disturbance = field(default_factory=Disturbance)
    seed: int = 0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.dt) and 0.0 < self.dt <= 0.1):
            raise ConfigurationError(f"control period dt {self.dt!r} s must lie in (0, 0.1]")
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            raise ConfigurationError(f"substeps {self.substeps!r} must be a positive integer")
        if self.integrator not in INTEGRATORS:
            raise ConfigurationError(f"integrator {self.integrator!r} is not one of {', '.join(INTEGRATORS)}")
        if not self.runaway_factor > 1.0:
            raise ConfigurationError(f"runaway_factor {self.runaway_factor!r} must exceed 1")

    @property
    def substep(self) -> float:
        """Integration step h [s]."""
        return self.dt / self.substeps


class Plant:
    """The true robot and its integrator.

    Args:
        robot: the "true" robot (e.g. ``nominal.perturbed(...)``).
        config: plant settings.
        q0: initial joint angles [rad].
        v0: initial joint velocities [rad/s]; zero if omitted.
    """

    def __init__(self, robot: Robot, config: PlantConfig, q0: np.ndarray, v0: np.ndarray | None = None) -> None:
        self.robot = robot
        self.config = config
        self._model = robot.model
        self._data = robot.model.createData()
        drive = robot.drive
        h = config.substep
        self._h = h
        self._armature = drive.armature
        coulomb_level = np.maximum(drive.coulomb_positive, -drive.coulomb_negative)
        if config.friction_smoothing is None:
            self.friction_smoothing = np.maximum(h * coulomb_level / drive.armature, 1e-6)
        else:
            eps = np.broadcast_to(np.asarray(config.friction_smoothing, float), (6,)).copy()
            stable = h * coulomb_level / drive.armature
            if np.any(~np.isfinite(eps)) or np.any(eps < stable):
                j = int(np.argmax(~np.isfinite(eps) | (eps < stable)))
                raise ConfigurationError(
                    f"friction_smoothing {eps[j]!r} rad/s at joint {j + 1} is below the stable minimum "
                    f"{stable[j]:.3g} rad/s for a {h * 1e3:g} ms step; raise it or add substeps"
                )
            self.friction_smoothing = eps
        self._stop_stiffness = 0.25 * drive.armature / h**2
        self._stop_damping = 0.5 * drive.armature / h
        self._lower = robot.joint_lower
        self._upper = robot.joint_upper
        self._torque_limit = drive.torque_limit
        self._negative_limit = -drive.torque_limit
        # the config's switches and the friction model as plain attributes: read every step
        self._friction = config.friction
        self._joint_stops = config.joint_stops
        self._saturate = config.torque_saturation
        self._substeps = config.substeps
        self._semi_implicit = config.integrator == "semi_implicit_euler"
        self._dt = config.dt
        self._drive = drive
        self._runaway = config.runaway_factor * drive.velocity_limit
        self._inverse_runaway = 1.0 / self._runaway
        self._runaway_floor = float(self._runaway.min())
        self._sensor_rng = np.random.default_rng(config.seed)
        self.disturbance = config.disturbance
        self.reset(q0, v0)

    def reset(self, q0: np.ndarray, v0: np.ndarray | None = None) -> None:
        """Put the robot at ``q0`` [rad] with speed ``v0`` [rad/s] and time 0."""
        q0 = np.array(q0, float)
        v0 = np.zeros(6) if v0 is None else np.array(v0, float)
        for name, value in (("q0", q0), ("v0", v0)):
            if value.shape != (6,) or not np.all(np.isfinite(value)):
                raise ConfigurationError(f"plant {name} {value!r} must be six finite numbers")
        self.q = q0
        self.v = v0
        self.t = 0.0
        self.steps = 0
        self.last_torque = np.zeros(6)
        self.last_saturated = _NONE_SATURATED
        self.last_saturated_any = False
        self.disturbance.reset()

    # ---- dynamics ---------------------------------------------------------------------

    def _friction_torque(self, v: np.ndarray) -> np.ndarray:
        """The drive's friction at speed ``v`` [N m] with the plant's smoothing."""
        return self._drive.friction_torque(v, self.friction_smoothing)

    def _external_beyond_stops(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Friction and joint-stop torques at (q, v) with a joint at or past its limit [N m]."""
        tau = -self._friction_torque(v) if self._friction else np.zeros(6)
        penetration = np.maximum(q - self._upper, 0.0) + np.minimum(q - self._lower, 0.0)
        outside = penetration != 0.0
        tau -= self._stop_stiffness * penetration + outside * self._stop_damping * v
        return tau

    def _acceleration(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        # the reductions directly (.all() adds a Python wrapper); NaN fails both tests
        if not self._joint_stops or (np.logical_and.reduce(q < self._upper) and np.logical_and.reduce(q > self._lower)):
            # within the stops (nearly always): tau - f is tau + (-f) exactly, one array fewer;
            # without friction tau + 0.0 is tau + zeros(6) (both turn -0.0 into +0.0)
            tau = tau - self._friction_torque(v) if self._friction else tau + 0.0
        else:
            tau = tau + self._external_beyond_stops(q, v)
        return pin.aba(self._model, self._data, q, v, tau, convention=ABA_CONVENTION)

    def step(self, tau_command: np.ndarray) -> np.ndarray:
        """Advance one control period under a commanded torque.

        Args:
            tau_command: joint torques from the controller [N m].

        Returns:
            The torque the drives applied, after saturation [N m].

        Raises:
            PlantDivergenceError: the command is not finite (the plant is not stepped)
                or the state became non-finite or ran away.
        """
        if type(tau_command) is not np.ndarray or tau_command.shape != (6,):
            tau_command = np.asarray(tau_command, float)
            if tau_command.shape != (6,):
                raise ConfigurationError(f"torque command must be six numbers, got shape {tau_command.shape}")
        if not math.isfinite(np.add.reduce(tau_command)):  # one scalar test: any NaN or inf spoils the sum
            j = int(np.argmax(~np.isfinite(tau_command)))
            raise PlantDivergenceError(
                f"non-finite torque command {float(tau_command[j])!r} at joint {j + 1}, t = {self.t:.4f} s; "
                "plant not stepped"
            )
        if self._saturate:
            tau = np.minimum(np.maximum(tau_command, self._negative_limit), self._torque_limit)
            self.last_saturated = tau != tau_command
            self.last_saturated_any = bool(np.logical_or.reduce(self.last_saturated))
        else:
            tau = tau_command
        self.last_torque = tau
        disturbance = self.disturbance
        tau_total = tau if disturbance.kind == "none" else tau + disturbance.torque(self.t, self._dt)
        self._integrate([tau_total] * self._substeps)
        return tau

    def step_substeps(self, torques: np.ndarray) -> np.ndarray:
        """Advance one control period under a torque that changes at every sub-step.

        This is how the servo loop drives the plant: the drive's current loop moves the
        delivered torque within the control period. No saturation here: the servo loop
        clips the command before its current loop, whose output stays within the limits.

        Args:
            torques: (substeps, 6) joint torques the drives deliver, one row per sub-step [N m].

        Returns:
            Their mean over the period [N m].

        Raises:
            PlantDivergenceError: a torque is not finite (the plant is not stepped) or the
                state became non-finite or ran away.
        """
        if type(torques) is not np.ndarray or torques.dtype != np.float64:
            torques = np.asarray(torques, float)
        if torques.shape != (self._substeps, 6):
            raise ConfigurationError(f"sub-step torques must have shape ({self._substeps}, 6), got {torques.shape}")
        if not math.isfinite(np.add.reduce(torques, axis=None)):
            i, j = np.argwhere(~np.isfinite(torques))[0]
            raise PlantDivergenceError(
                f"non-finite torque {torques[i, j]!r} at joint {j + 1}, t = {self.t:.4f} s; plant not stepped"
            )
        # the mean as numpy's mean computes it (sum, then divide by the count), without its wrapper
        self.last_torque = np.add.reduce(torques, axis=0) / self._substeps
        self.last_saturated = _NONE_SATURATED
        self.last_saturated_any = False
        disturbance = self.disturbance
        if disturbance.kind != "none":
            torques = torques + disturbance.torque(self.t, self._dt)
        self._integrate(list(torques))
        return self.last_torque

    def _integrate(self, tau_totals: list[np.ndarray]) -> None:
        """Integrate one control period, sub-step i under the total joint torque ``tau_totals[i]`` [N m]."""
        q, v, h = self.q, self.v, self._h
        q, v = integrate_substeps(self._acceleration, q, v, h, tau_totals, self._semi_implicit)
        self.steps += 1
        self.t = self.steps * self._dt
        # NaN fails every comparison, so this one test catches NaN, inf and runaway speed (the
        # slowest joint's runaway speed first, the exact per-joint test only past it); a finite
        # speed keeps a finite q finite.
        if not (np.maximum.reduce(np.abs(v)) < self._runaway_floor) and not (
            (np.abs(v) * self._inverse_runaway).max() < 1.0 and math.isfinite(q.sum())
        ):
            bad = ~np.isfinite(q) | ~np.isfinite(v) | (np.abs(v) >= self._runaway)
            j = int(np.argmax(bad))
            raise PlantDivergenceError(
                f"plant diverged at joint {j + 1}, t = {self.t:.4f} s: "
                f"q = {float(q[j])!r} rad, v = {float(v[j])!r} rad/s "
                f"(runaway above {self._runaway[j]:.3g} rad/s)"
            )
        self.q, self.v = q, v

    def measure(self) -> Measurement:
        """The joint sensors' reading of the current state."""
        sensor = self.config.sensor
        q, qd = self.q, self.v
        if sensor.position_noise > 0.0:
            q = q + self._sensor_rng.normal(0.0, sensor.position_noise, 6)
        if sensor.velocity_noise > 0.0:
            qd = qd + self._sensor_rng.normal(0.0, sensor.velocity_noise, 6)
        if sensor.quantize:
            resolution = self.robot.drive.encoder_resolution
            q = np.round(q / resolution) * resolution
        # no copies needed: the plant never writes into its state arrays, it replaces them
        return Measurement(self.t, q, qd)

    def energy(self) -> float:
        """Kinetic plus potential energy of the true robot [J] (armature included in the kinetic part)."""
        kinetic = 0.5 * self.v @ (self.robot.mass_matrix(self.q) @ self.v)
        return float(kinetic + pin.computePotentialEnergy(self._model, self._data, self.q))
