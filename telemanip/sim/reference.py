"""Joint references for the controller, derived from a tip trajectory through the trocar."""

from abc import ABC, abstractmethod
from collections.abc import Callable

import numpy as np

from telemanip.errors import UnreachableTargetError
from telemanip.model.signals import JointReference
from telemanip.model.trocar import TrocarKinematics
from telemanip.sim.trajectory import TipTrajectory


def solve_sample(kinematics: TrocarKinematics, trajectory: TipTrajectory, t: float, seed: np.ndarray) -> JointReference:
    """The joint reference of ``trajectory`` at time ``t`` [s], solved through the trocar from ``seed``.

    Raises:
        UnreachableTargetError: the sample cannot be reached (with its time in the message).
    """
    p, v, a = trajectory.sample(t)
    try:
        return kinematics.reference(seed, p, v, a)
    except UnreachableTargetError as error:
        raise UnreachableTargetError(f"scenario refused at t = {t:.3f} s: {error}") from None


class ReferenceSource(ABC):
    """Where the controller's reference comes from, one sample per control step."""

    @abstractmethod
    def at(self, step: int) -> JointReference:
        """The reference at control step ``step`` (time ``step * dt``)."""

    @property
    @abstractmethod
    def initial_q(self) -> np.ndarray:
        """Joint angles the run starts at [rad]."""

    def prepare(self, steps: int, progress: Callable[[float], None] | None = None) -> None:  # noqa: B027
        """Compute (and so validate) the first ``steps`` samples before a run. Optional."""


class TrajectoryReference(ReferenceSource):
    """The joint reference of a tip trajectory, solved sample by sample and cached.

    Each sample is solved from the previous one (IK continuation), so the roll stays
    continuous and the IK branch never changes; velocities and accelerations come
    from the constraint Jacobian (:meth:`TrocarKinematics.joint_reference`).

    Args:
        kinematics: trocar kinematics of the nominal robot.
        trajectory: the tip trajectory.
        dt: control period [s].
        q_seed: joints to solve the first sample from [rad]; the trocar's home if None.

    Raises:
        UnreachableTargetError: the first sample cannot be reached.
    """

    def __init__(
        self,
        kinematics: TrocarKinematics,
        trajectory: TipTrajectory,
        dt: float,
        q_seed: np.ndarray | None = None,
    ) -> None:
        self.kinematics = kinematics
        self.trajectory = trajectory
        self.dt = dt
        seed = kinematics.home() if q_seed is None else np.asarray(q_seed, float)
        self._samples: list[JointReference] = [self._solve(0, seed)]

    def _solve(self, step: int, seed: np.ndarray) -> JointReference:
        return solve_sample(self.kinematics, self.trajectory, step * self.dt, seed)

    @property
    def initial_q(self) -> np.ndarray:
        return self._samples[0].q.copy()

    def at(self, step: int) -> JointReference:
        samples = self._samples
        while len(samples) <= step:
            samples.append(self._solve(len(samples), samples[-1].q))
        return samples[step]

    def prepare(self, steps: int, progress: Callable[[float], None] | None = None) -> None:
        chunk = max(1, steps // 20)
        for start in range(len(self._samples), steps + 1, chunk):
            self.at(min(start + chunk - 1, steps))
            if progress is not None:
                progress(min(start + chunk, steps + 1) / (steps + 1))


class StreamingTrajectoryReference(ReferenceSource):
    """The joint reference of a tip trajectory solved one sample ahead and never stored.

    For runs without an end (the app's circle loops for as long as it is shown):
    memory stays constant, at the price of one trocar solve per control step.

    Args:
        kinematics: trocar kinematics of the nominal robot.
        trajectory: the tip trajectory (sampled at ``(step - start_step) * dt``).
        dt: control period [s].
        start_step: control step at which the trajectory's time is 0.
        q_seed: joints to solve the first sample from [rad]; the trocar's home if None.
    """

    def __init__(
        self,
        kinematics: TrocarKinematics,
        trajectory: TipTrajectory,
        dt: float,
        start_step: int = 0,
        q_seed: np.ndarray | None = None,
    ) -> None:
        self.kinematics = kinematics
        self.trajectory = trajectory
        self.dt = dt
        self.start_step = start_step
        seed = kinematics.home() if q_seed is None else np.asarray(q_seed, float)
        self._window: dict[int, JointReference] = {start_step: self._solve(start_step, seed)}

    def _solve(self, step: int, seed: np.ndarray) -> JointReference:
        # past its end a trajectory holds its last point at rest (TipTrajectory.sample)
        return solve_sample(self.kinematics, self.trajectory, (step - self.start_step) * self.dt, seed)

    @property
    def initial_q(self) -> np.ndarray:
        return self._window[self.start_step].q.copy()

    def at(self, step: int) -> JointReference:
        window = self._window
        if step in window:
            return window[step]
        latest = max(window)
        if step < latest:
            raise IndexError(f"step {step} was dropped; the reference keeps only the latest samples")
        while latest < step:
            window[latest + 1] = self._solve(latest + 1, window[latest].q)
            latest += 1
        for old in [k for k in window if k < step - 2]:
            del window[old]
        return window[step]
