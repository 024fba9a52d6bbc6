"""The control laws evaluated for N trials at once, on (6, N) arrays.

One function per law holds its whole equation (DESIGN.md section 4) on column
batches; a thin class per law keeps its per-trial gains as (6, N) arrays and its
state (the fuzzy weights of the adaptive law). Every trial has its own gains, so a
batch can sweep them. The model part ``M_hat qdd_r + N_hat`` is one batched rnea of
the nominal model (:class:`~telemanip.model.batch_dynamics.BatchDynamics`), shared by
all trials. With N = 1 each function is the single-trial law; a test checks every
batched trial against its single run with the classes of :mod:`telemanip.controllers`.

The law without a batched form yet: ``slotine_li`` (pinocchio has no batched regressor).
"""

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from typing import ClassVar, NamedTuple

import numpy as np

from telemanip.controllers.base import Controller
from telemanip.controllers.sliding import saturation_slope
from telemanip.errors import ConfigurationError
from telemanip.model.batch_dynamics import BatchDynamics
from telemanip.model.batch_signals import BatchJointReference, BatchMeasurement

#: rnea(q, qd, qdd) -> M_hat qdd + N_hat per column [N m].
InverseDynamics = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


class BatchSurface(NamedTuple):
    """The sliding variables of N trials, (6, N) each (the batched laws need no qd_r).

    Attributes:
        e: joint error q_d - q [rad].
        e_dot: joint rate error [rad/s].
        s: sliding variable e_dot + lambda e [rad/s].
        qdd_r: reference acceleration qdd_d + lambda e_dot [rad/s^2].
    """

    e: np.ndarray
    e_dot: np.ndarray
    s: np.ndarray
    qdd_r: np.ndarray


def sliding_surface(q: np.ndarray, qd: np.ndarray, reference: BatchJointReference, lam: np.ndarray) -> BatchSurface:
    """e, e_dot, s = e_dot + lambda e and qdd_r = qdd_d + lambda e_dot per column (as ``SlidingSurfaceController``)."""
    e = reference.q - q
    e_dot = reference.qd - qd
    return BatchSurface(e, e_dot, e_dot + lam * e, reference.qdd + lam * e_dot)


def saturation(s: np.ndarray, slope: np.ndarray) -> np.ndarray:
    """sat(s / phi) with ``slope`` = :func:`saturation_slope` (phi): the sign function where phi is 0."""
    ratio = s * slope
    np.minimum(ratio, 1.0, out=ratio)
    return np.maximum(ratio, -1.0, out=ratio)


def pd_ctc_torque(
    rnea: InverseDynamics, q: np.ndarray, qd: np.ndarray, reference: BatchJointReference, Kp: np.ndarray, Kv: np.ndarray
) -> np.ndarray:
    """PD computed torque, tau = M_hat (qdd_d + Kv e_dot + Kp e) + N_hat [N m].

    Args:
        rnea: the nominal model's batched inverse dynamics.
        q: (6, N) measured joint angles [rad].
        qd: (6, N) measured joint velocities [rad/s].
        reference: the references.
        Kp: (6, N) position gains [1/s^2].
        Kv: (6, N) velocity gains [1/s].
    """
    e = reference.q - q
    e_dot = reference.qd - qd
    return rnea(q, qd, reference.qdd + Kv * e_dot + Kp * e)


def smc_ctc_torque(
    rnea: InverseDynamics,
    q: np.ndarray,
    qd: np.ndarray,
    reference: BatchJointReference,
    lam: np.ndarray,
    K_D: np.ndarray,
    K: np.ndarray,
    slope: np.ndarray,
) -> tuple[np.ndarray, BatchSurface]:
    """Sliding-mode computed torque, tau = M_hat qdd_r + N_hat + K_D s + K sat(s / phi) [N m].

    Args:
        rnea: the nominal model's batched inverse dynamics.
        q: (6, N) measured joint angles [rad].
        qd: (6, N) measured joint velocities [rad/s].
        reference: the references.
        lam: (6, N) surface slopes [1/s].
        K_D: (6, N) linear gains on s [N m s/rad].
        K: (6, N) switching gains [N m].
        slope: (6, N) 1 / phi of the boundary layers [s/rad].

    Returns:
        The torque and the sliding variables.
    """
    sv = sliding_surface(q, qd, reference, lam)
    tau = rnea(q, qd, sv.qdd_r)
    return tau + K_D * sv.s + K * saturation(sv.s, slope), sv


def normalised_gaussian_basis(x: np.ndarray, centres: np.ndarray, inv_two_var: np.ndarray) -> np.ndarray:
    """xi(x) of a one-input normalised Gaussian basis per joint and trial: (terms, 6, N).

    The terms run along the first axis, so that every elementwise operation on the
    fuzzy weights runs long inner loops over the 6 x N joints and trials.

    Args:
        x: (6, N) inputs (N = 1 for a reference every trial shares).
        centres: (terms, 6, 1) Gaussian centres per joint.
        inv_two_var: (terms, 6, 1) 1 / (2 sigma^2).
    """
    d = x - centres
    exponent = d * d * inv_two_var
    # the smallest exponent cancels in the normalisation; subtracting it keeps far inputs finite
    exponent -= exponent.min(axis=0)
    grade = np.exp(-exponent)
    return grade / grade.sum(axis=0)


def afsmc_ctc_torque(
    rnea: InverseDynamics,
    q: np.ndarray,
    qd: np.ndarray,
    reference: BatchJointReference,
    gains: dict[str, np.ndarray],
    slope: np.ndarray,
    theta: np.ndarray,
    coulomb: np.ndarray,
    basis: tuple[np.ndarray, np.ndarray],
    dt: float,
) -> tuple[np.ndarray, BatchSurface, np.ndarray, np.ndarray]:
    """Adaptive fuzzy sliding computed torque; adapts ``theta`` and ``coulomb`` in place over the step that follows.

    tau = M_hat qdd_r + N_hat + K_D s + W sat(s / phi) + F_hat,
    F_hat_j = theta_j^T xi(qd_d_j) + c_j tanh(qd_d_j / eps), theta' = Gamma s xi projected onto
    |theta| <= theta_max, c' = Gamma_c s tanh(qd_d / eps) projected onto [0, theta_max].

    Args:
        rnea: the nominal model's batched inverse dynamics.
        q: (6, N) measured joint angles [rad].
        qd: (6, N) measured joint velocities [rad/s].
        reference: the references.
        gains: (6, N) arrays ``lambda``, ``K_D``, ``W``, ``Gamma``, ``theta_max``, ``gamma_coulomb``,
            ``coulomb_smoothing``.
        slope: (6, N) 1 / phi of the boundary layers [s/rad].
        theta: (terms, 6, N) fuzzy weights [N m], updated in place.
        coulomb: (6, N) learned Coulomb levels [N m], updated in place.
        basis: (centres, 1 / (2 sigma^2)) of the velocity partition, (terms, 6, 1) each.
        dt: control period [s].

    Returns:
        The torque, the sliding variables, the fuzzy torque F_hat, and the compensation
        W sat(s / phi) + F_hat (the part standing for what the model lacks) [N m].
    """
    sv = sliding_surface(q, qd, reference, gains["lambda"])
    xi = normalised_gaussian_basis(reference.qd, *basis)
    direction = np.tanh(reference.qd / gains["coulomb_smoothing"])
    f_hat = (theta * xi).sum(axis=0) + coulomb * direction
    tau = rnea(q, qd, sv.qdd_r) + gains["K_D"] * sv.s
    compensation = gains["W"] * saturation(sv.s, slope) + f_hat
    tau += compensation
    theta += (dt * gains["Gamma"] * sv.s) * xi
    coulomb += dt * gains["gamma_coulomb"] * sv.s * direction
    bound = gains["theta_max"]
    np.minimum(coulomb, bound, out=coulomb)
    np.maximum(coulomb, 0.0, out=coulomb)
    np.minimum(theta, bound, out=theta)
    np.maximum(theta, -bound, out=theta)
    return tau, sv, f_hat, compensation


def fuzzy_smc_ctc_torque(
    rnea: InverseDynamics,
    q: np.ndarray,
    qd: np.ndarray,
    sv: BatchSurface,
    gains: dict[str, np.ndarray],
    s_dot: np.ndarray,
    surface: Callable[[np.ndarray, np.ndarray], np.ndarray],
) -> tuple[np.ndarray, np.ndarray]:
    """Mamdani fuzzy sliding computed torque, tau = M_hat qdd_r + N_hat + K_D s + K u(s / phi, s_dot / phi_dot).

    Args:
        rnea: the nominal model's batched inverse dynamics.
        q: (6, N) measured joint angles [rad].
        qd: (6, N) measured joint velocities [rad/s].
        sv: this step's sliding variables (:func:`sliding_surface`).
        gains: (6, N) arrays ``K_D``, ``K``, ``phi``, ``phi_dot``.
        s_dot: (6, N) filtered rate of s [rad/s^2].
        surface: the tabulated rule base u(x, y), elementwise on arrays of one shape.

    Returns:
        The torque and the fuzzy output u.
    """
    u = surface(sv.s / np.maximum(gains["phi"], 1e-12), s_dot / gains["phi_dot"])
    tau = rnea(q, qd, sv.qdd_r)
    return tau + gains["K_D"] * sv.s + gains["K"] * u, u


def pd_gravity_torque(
    gravity: Callable[[np.ndarray], np.ndarray],
    q: np.ndarray,
    qd: np.ndarray,
    reference: BatchJointReference,
    Kp: np.ndarray,
    Kd: np.ndarray,
) -> np.ndarray:
    """PD plus nominal gravity, tau = Kp e + Kd e_dot + g_hat(q) [N m] (gains in torque units)."""
    return Kp * (reference.q - q) + Kd * (reference.qd - qd) + gravity(q)


class BatchLaw(ABC):
    """A control law for N trials: per-trial gains as (6, N) arrays, the nominal model shared.

    Args:
        dynamics: batched dynamics of the nominal model.
        gains: each gain of the law as a (6, N) array.
        dt: control period [s].
    """

    name: ClassVar[str] = ""

    def __init__(self, dynamics: BatchDynamics, gains: dict[str, np.ndarray], dt: float) -> None:
        self.dynamics = dynamics
        self.gains = gains
        self.dt = dt
        self.size = next(iter(gains.values())).shape[1] if gains else 0
        self.reset()

    @classmethod
    def from_controllers(cls, controllers: Sequence[Controller], dynamics: BatchDynamics) -> "BatchLaw":
        """The batched law of N single-trial controllers of this law, with their gains, one trial each."""
        controllers = list(controllers)
        if not controllers:
            raise ConfigurationError("a batched law needs at least one controller")
        for n, controller in enumerate(controllers):
            if controller.name != cls.name:
                raise ConfigurationError(f"trial {n} runs {controller.name!r}; this batch runs {cls.name!r}")
            if controller.dt != controllers[0].dt:
                raise ConfigurationError(
                    f"trial {n} has control period {controller.dt!r} s, trial 0 {controllers[0].dt!r} s"
                )
        gains = {
            name: np.asfortranarray(np.column_stack([c.gains[name] for c in controllers]))
            for name in controllers[0].gains
        }
        return cls(dynamics, gains, controllers[0].dt, **cls.structure_of(controllers))

    @classmethod
    def structure_of(cls, controllers: Sequence[Controller]) -> dict:
        """What the single controllers hold beyond their gains (e.g. a fuzzy partition), as constructor keywords."""
        return {}

    def reset(self) -> None:  # noqa: B027 - stateless laws keep it empty
        """Forget internal state."""

    @abstractmethod
    def __call__(self, measurement: BatchMeasurement, reference: BatchJointReference) -> np.ndarray:
        """(6, N) joint torque commands [N m]."""

    @property
    def signals(self) -> dict[str, np.ndarray]:
        """Internal signals per trial, (6, N) each."""
        return {}

    @property
    def compensation(self) -> np.ndarray | None:
        """(6, N) part of the last command standing for what the model lacks [N m], or None.

        As :attr:`Controller.compensation <telemanip.controllers.base.Controller.compensation>`:
        the loop takes it out of the torque it feeds a model-based observer.
        """
        return None


class BatchPDComputedTorque(BatchLaw):
    """:func:`pd_ctc_torque` with per-trial ``Kp``, ``Kv``."""

    name = "pd_ctc"

    def __call__(self, measurement: BatchMeasurement, reference: BatchJointReference) -> np.ndarray:
        g = self.gains
        return pd_ctc_torque(self.dynamics.rnea, measurement.q, measurement.qd, reference, g["Kp"], g["Kv"])


class BatchSlidingModeComputedTorque(BatchLaw):
    """:func:`smc_ctc_torque` with per-trial ``lambda``, ``K_D``, ``K``, ``phi``."""

    name = "smc_ctc"

    def reset(self) -> None:
        self._slope = saturation_slope(self.gains["phi"])
        self._last_s = np.zeros((6, self.size))

    def __call__(self, measurement: BatchMeasurement, reference: BatchJointReference) -> np.ndarray:
        g = self.gains
        tau, sv = smc_ctc_torque(
            self.dynamics.rnea, measurement.q, measurement.qd, reference, g["lambda"], g["K_D"], g["K"], self._slope
        )
        self._last_s = sv.s
        return tau

    @property
    def signals(self) -> dict[str, np.ndarray]:
        return {"s": self._last_s.copy()}


class BatchAdaptiveFuzzySlidingComputedTorque(BatchLaw):
    """:func:`afsmc_ctc_torque` with per-trial gains and fuzzy weights (terms x 6 x N)."""

    name = "afsmc_ctc"

    def __init__(
        self, dynamics: BatchDynamics, gains: dict[str, np.ndarray], dt: float, basis: tuple[np.ndarray, np.ndarray]
    ) -> None:
        """Args as :class:`BatchLaw`, and ``basis``: (centres, 1 / (2 sigma^2)) of the velocity partition."""
        self.basis = basis
        super().__init__(dynamics, gains, dt)

    @classmethod
    def structure_of(cls, controllers: Sequence[Controller]) -> dict:
        """The single laws' fuzzy partition (the same for every trial)."""
        basis = controllers[0].basis
        for n, controller in enumerate(controllers):
            other = controller.basis
            if not (
                np.array_equal(other.centres[0], basis.centres[0]) and np.array_equal(other.sigmas[0], basis.sigmas[0])
            ):
                raise ConfigurationError(f"trial {n} has another fuzzy partition than trial 0")
        if len(basis.centres) != 1:
            raise ConfigurationError(f"the batched adaptive law has one fuzzy input, not {len(basis.centres)}")
        return {"basis": (basis.centres[0].T[:, :, None].copy(), (0.5 / basis.sigmas[0] ** 2).T[:, :, None].copy())}

    def reset(self) -> None:
        """Forget the learned fuzzy weights and Coulomb levels (both 0)."""
        self._slope = saturation_slope(self.gains["phi"])
        self.theta = np.zeros((self.basis[0].shape[0], 6, self.size))
        self.coulomb = np.zeros((6, self.size))
        self._last_s = np.zeros((6, self.size))
        self._last_f = np.zeros((6, self.size))
        self._compensation = np.zeros((6, self.size))

    def __call__(self, measurement: BatchMeasurement, reference: BatchJointReference) -> np.ndarray:
        tau, sv, f_hat, self._compensation = afsmc_ctc_torque(
            self.dynamics.rnea,
            measurement.q,
            measurement.qd,
            reference,
            self.gains,
            self._slope,
            self.theta,
            self.coulomb,
            self.basis,
            self.dt,
        )
        self._last_s, self._last_f = sv.s, f_hat
        return tau

    @property
    def compensation(self) -> np.ndarray:
        """The fuzzy estimate plus the robust term, (6, N) [N m]."""
        return self._compensation

    @property
    def signals(self) -> dict[str, np.ndarray]:
        return {
            "s": self._last_s.copy(),
            "fuzzy_torque": self._last_f.copy(),
            "theta_norm": np.linalg.norm(self.theta, axis=0),
        }


class BatchPDGravity(BatchLaw):
    """:func:`pd_gravity_torque` with per-trial ``Kp``, ``Kd`` [N m/rad, N m s/rad]."""

    name = "pd_gravity"

    def __call__(self, measurement: BatchMeasurement, reference: BatchJointReference) -> np.ndarray:
        g = self.gains
        return pd_gravity_torque(self.dynamics.gravity, measurement.q, measurement.qd, reference, g["Kp"], g["Kd"])


class BatchFuzzySlidingComputedTorque(BatchLaw):
    """:func:`fuzzy_smc_ctc_torque` with per-trial gains and s_dot filters, the rule base shared."""

    name = "fuzzy_smc_ctc"

    def __init__(
        self,
        dynamics: BatchDynamics,
        gains: dict[str, np.ndarray],
        dt: float,
        surface: Callable[[np.ndarray, np.ndarray], np.ndarray],
    ) -> None:
        """Args as :class:`BatchLaw`, and ``surface``: the tabulated rule base of the single law."""
        self.surface = surface
        super().__init__(dynamics, gains, dt)

    @classmethod
    def structure_of(cls, controllers: Sequence[Controller]) -> dict:
        """The single laws' lookup surface (one table shared by every instance)."""
        return {"surface": controllers[0]._surface}

    def reset(self) -> None:
        """Forget the s_dot filters' state."""
        self._s_prev: np.ndarray | None = None
        self._t_prev = -np.inf
        self._s_dot = np.zeros((6, self.size))
        self._last_s = np.zeros((6, self.size))
        self._u = np.zeros((6, self.size))
        self._alpha = 1.0 - np.exp(-self.gains["derivative_cutoff"] * self.dt)

    def __call__(self, measurement: BatchMeasurement, reference: BatchJointReference) -> np.ndarray:
        sv = sliding_surface(measurement.q, measurement.qd, reference, self.gains["lambda"])
        self._update_rate(sv.s, measurement.t)
        tau, self._u = fuzzy_smc_ctc_torque(
            self.dynamics.rnea, measurement.q, measurement.qd, sv, self.gains, self._s_dot, self.surface
        )
        self._last_s = sv.s
        return tau

    def _update_rate(self, s: np.ndarray, t: float) -> None:
        """Filtered backward difference of s; restarts from 0 after a gap in time (all trials share the clock)."""
        if self._s_prev is None or abs(t - self._t_prev - self.dt) > 0.5 * self.dt:
            self._s_dot = np.zeros((6, self.size))
        else:
            self._s_dot = self._s_dot + self._alpha * ((s - self._s_prev) / self.dt - self._s_dot)
        self._s_prev = s
        self._t_prev = t

    @property
    def signals(self) -> dict[str, np.ndarray]:
        return {"s": self._last_s.copy(), "s_dot": self._s_dot.copy(), "fuzzy_output": self._u.copy()}


#: The laws with a batched form, by registered name.
BATCH_LAWS: dict[str, type[BatchLaw]] = {
    cls.name: cls
    for cls in (
        BatchPDComputedTorque,
        BatchSlidingModeComputedTorque,
        BatchAdaptiveFuzzySlidingComputedTorque,
        BatchFuzzySlidingComputedTorque,
        BatchPDGravity,
    )
}


def batch_law(controllers: Sequence[Controller], dynamics: BatchDynamics) -> BatchLaw:
    """The batched law of N single-trial controllers (all of one law), one trial each.

    Raises:
        ConfigurationError: no controllers, mixed laws, or a law without a batched form.
    """
    controllers = list(controllers)
    if not controllers:
        raise ConfigurationError("a batched law needs at least one controller")
    name = controllers[0].name
    if name not in BATCH_LAWS:
        raise ConfigurationError(f"law {name!r} has no batched form yet; batched laws: {', '.join(BATCH_LAWS)}")
    return BATCH_LAWS[name].from_controllers(controllers, dynamics)
