"""The joint reference of live teleoperation: master target -> tremor filter -> trocar IK.

Each control step the filtered tip command is solved through the trocar from the
previous joint reference (so the roll stays continuous). A target the arm cannot
reach is replaced by the nearest feasible one (:meth:`TrocarKinematics.solve_report`);
the tip velocity and acceleration are then zeroed for that sample, so the reference
never asks to keep pushing past a limit.

``hold`` freezes the reference at given joints with zero velocity: the arm holds.
``resume`` restarts the filter at the held tip, at rest, so nothing jumps.

Thread safety: :meth:`set_target` may be called from any thread (it swaps one array);
everything else belongs to the control loop's thread.
"""

import numpy as np

from telemanip.model.signals import JointReference
from telemanip.model.trocar import TrocarKinematics
from telemanip.sim.reference import ReferenceSource
from telemanip.teleop.tip_filter import UNFILTERED_CUTOFF_HZ, TipFilter


class TeleopReference(ReferenceSource):
    """A reference that follows a live tip target.

    Args:
        kinematics: trocar kinematics of the nominal robot.
        dt: control period [s].
        q_start: joints to start from [rad]; the trocar's home if None.
        cutoff_hz: tremor-filter cutoff [Hz].
        max_speed: tip speed limit [m/s].
    """

    def __init__(
        self,
        kinematics: TrocarKinematics,
        dt: float,
        q_start: np.ndarray | None = None,
        cutoff_hz: float = 2.0,
        max_speed: float = 0.05,
    ) -> None:
        self.kinematics = kinematics
        self.dt = dt
        q = kinematics.home() if q_start is None else np.asarray(q_start, float)
        tip = kinematics.tip_position(q)
        self.filter = TipFilter(tip, cutoff_hz, max_speed)
        self.tremor_filter = True
        self._tremor_cutoff = cutoff_hz
        self._target = tip.copy()
        self._initial_q = q.copy()
        self._step = 0
        self._current = JointReference(q.copy(), np.zeros(6), np.zeros(6), tip.copy())
        self._next: JointReference | None = None
        self.held = False
        self.limits_acted: tuple[str, ...] = ()

    @property
    def initial_q(self) -> np.ndarray:
        return self._initial_q.copy()

    @property
    def target(self) -> np.ndarray:
        """The unfiltered tip target [m, trocar frame]."""
        return self._target.copy()

    def set_target(self, tip: np.ndarray) -> None:
        """New tip target [m, trocar frame] (from the master mapping)."""
        tip = np.array(tip, float)
        if tip.shape == (3,) and np.all(np.isfinite(tip)):
            self._target = tip

    def set_tremor_filter(self, enabled: bool, cutoff_hz: float | None = None) -> None:
        """Turn the tremor filter on or off, or change its cutoff [Hz]."""
        if cutoff_hz is not None:
            TipFilter(np.zeros(3), cutoff_hz)  # validates before anything changes
            self._tremor_cutoff = float(cutoff_hz)
        self.tremor_filter = bool(enabled)
        self.filter.set_cutoff(self._tremor_cutoff if self.tremor_filter else UNFILTERED_CUTOFF_HZ)

    def restart(self, step: int, q: np.ndarray) -> None:
        """Start over at control step ``step`` from joints ``q``, at rest (after a reset or a hold)."""
        tip = self.kinematics.tip_position(q)
        self.filter.reset(tip)
        self._target = tip.copy()
        self._step = step
        self._current = JointReference(np.array(q, float), np.zeros(6), np.zeros(6), tip)
        self._next = None

    def hold(self, step: int, q: np.ndarray) -> None:
        """Hold the arm at joints ``q`` from control step ``step`` on."""
        self.restart(step, q)
        self.held = True

    def resume(self, step: int, q: np.ndarray) -> None:
        """Leave the hold: follow the target again, starting at rest where the arm is."""
        self.restart(step, q)
        self.held = False

    def at(self, step: int) -> JointReference:
        if step == self._step:
            return self._current
        if step == self._step + 1:
            if self._next is None:
                self._next = self._advance()
            return self._next
        if step == self._step + 2 and self._next is not None:
            self._step, self._current = self._step + 1, self._next
            self._next = self._advance()
            return self._next
        # any other step: the loop moved on without us (a reset); restart there
        self.restart(step, self._current.q)
        return self._current

    def _advance(self) -> JointReference:
        previous = self._next if self._next is not None else self._current
        if self.held:
            return previous
        sample = self.filter.step(self._target, self.dt)
        if not sample.velocity.any() and np.array_equal(sample.position, previous.tip):
            return previous  # at rest on the target: nothing to solve
        solution = self.kinematics.solve_report(sample.position, previous.q)
        self.limits_acted = solution.limits_acted
        if solution.limits_acted:
            self.filter.reset(solution.target)  # the filter waits at the limit instead of winding up
            qd, qdd = np.zeros(6), np.zeros(6)
        else:
            qd, qdd = self.kinematics.joint_reference(solution.q, sample.velocity, sample.acceleration)
        return JointReference(solution.q, qd, qdd, solution.target.copy())
