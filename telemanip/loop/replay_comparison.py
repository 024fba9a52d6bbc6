"""How a replay of a session log differs from the log, sample by sample at the logged instants.

Both replays use it: a headless run's (:mod:`telemanip.studies.replay`), which is deterministic
and so must equal its log to the last bit, and an app session's
(:mod:`telemanip.engine.session_replay`), which drives the session's logged joint reference
and meets the logged one at every logged instant. Two arms that track one desired tip differ by
at most the sum of their distances from it; so the app replay's tolerance at each instant is the
logged plus the replayed tip error there, and its desired tip must equal the logged one.
"""

import math
from dataclasses import dataclass, field

import numpy as np

from telemanip.errors import ConfigurationError
from telemanip.loop.session_log import SessionLog, SessionRecord
from telemanip.model.trocar_kinematics import TrocarKinematics

#: Largest difference between the replayed and the logged desired tip at a logged instant that
#: still counts as the same reference [mm]: JSON carries a float's 17 digits, so the logged
#: numbers are the session's own; what is left is a spline's rounding at its knots (1e-16 m).
SAME_REFERENCE_MM = 1e-9


@dataclass(frozen=True)
class ReplayComparison:
    """How a replay differs from its log.

    Attributes:
        samples: logged instants compared.
        joint_difference_max_rad: largest |q_replay - q_logged| over joints and instants [rad].
        tip_difference_max_mm: largest distance between replayed and logged tips [mm].
        tip_difference_rms_mm: its RMS over the instants [mm].
        desired_tip_difference_max_mm: largest distance between replayed and logged desired tips [mm].
        logged_tip_error_max_mm: largest tip error in the log [mm].
        replay_tip_error_max_mm: largest tip error of the replay [mm].
        source: what was replayed (``attachment``, ``configuration``, ``master topic``, ``joint reference``).
        exact: the replay is deterministic and must equal the log to the last bit.
        tolerance_max_mm: the largest per-instant tolerance of the tip difference [mm] (0 if exact).
        within_tolerance: every instant's tip difference within its tolerance, and the same desired tip.
        worst_time_s: the instant of the largest tip difference [s].
        kind: ``telemanip run`` or ``app session``.
        redone: what the session did that the replay did again, with when (one line each).
        not_reproduced: what the replay cannot reproduce, with when and why (one line each).
    """

    samples: int
    joint_difference_max_rad: float
    tip_difference_max_mm: float
    tip_difference_rms_mm: float
    desired_tip_difference_max_mm: float
    logged_tip_error_max_mm: float
    replay_tip_error_max_mm: float
    source: str
    exact: bool = True
    tolerance_max_mm: float = 0.0
    within_tolerance: bool = True
    worst_time_s: float = math.nan
    kind: str = "telemanip run"
    redone: tuple[str, ...] = ()
    not_reproduced: tuple[str, ...] = ()

    def format(self) -> str:
        """A readable report, units on every number, the tolerance and its derivation beside it."""
        lines = [
            f"replayed {self.samples} logged samples of {'an' if self.kind[0] in 'aeiou' else 'a'} {self.kind} "
            f"log from the {self.source}: "
            f"largest joint difference {self.joint_difference_max_rad:.3e} rad, "
            f"largest tip difference {self.tip_difference_max_mm:.4f} mm "
            f"(RMS {self.tip_difference_rms_mm:.4f} mm, at t = {self.worst_time_s:.3f} s); "
            f"max tip error logged {self.logged_tip_error_max_mm:.4f} mm, "
            f"replayed {self.replay_tip_error_max_mm:.4f} mm"
        ]
        if self.exact:
            lines.append(
                "tolerance 0: a headless run is deterministic, so its replay must equal it to the last bit"
                + (" (it does)" if self.within_tolerance else f" (it does NOT: {self.tip_difference_max_mm:.4f} mm)")
            )
        else:
            lines.append(
                f"desired tip: largest difference {self.desired_tip_difference_max_mm:.2e} mm from the logged one "
                f"at the logged instants (the same reference: at most {SAME_REFERENCE_MM:g} mm)"
            )
            lines.append(
                "tolerance at each instant: the logged plus the replayed tip error there (largest "
                f"{self.tolerance_max_mm:.4f} mm): both arms track that same desired tip, so they can differ "
                "by no more; the log holds the reference every 10 ms, not between, and the encoder's counts and "
                "the friction make a path of their own out of that difference"
            )
            lines.append("within tolerance at every instant" if self.within_tolerance else "NOT within tolerance")
        lines += [f"redone as logged: {line}" for line in self.redone]
        lines += [f"not reproduced: {line}" for line in self.not_reproduced]
        return "\n".join(lines)


@dataclass(frozen=True, eq=False)
class ReplayRun:
    """A log and its replay, sample by sample at the logged instants.

    Attributes:
        t: the logged instants compared [s].
        logged_q: (n, 6) logged joint angles [rad].
        replay_q: (n, 6) replayed joint angles [rad].
        logged_tip: (n, 3) logged tip positions, trocar frame [m].
        replay_tip: (n, 3) replayed tip positions [m].
        logged_tip_desired: (n, 3) logged desired tips [m].
        replay_tip_desired: (n, 3) replayed desired tips [m].
        logged_tip_error_mm: (n,) logged tip error [mm].
        replay_tip_error_mm: (n,) replayed tip error [mm].
        logged_tip_error_max_mm: largest tip error of the whole log [mm].
        source: what was replayed (see :class:`ReplayComparison`).
        exact: the replay must equal the log to the last bit.
        kind: ``telemanip run`` or ``app session``.
        redone: what the replay did again as the session did it.
        not_reproduced: what it cannot reproduce, and why.
        configuration: the replayed run's configuration.
    """

    t: np.ndarray
    logged_q: np.ndarray
    replay_q: np.ndarray
    logged_tip: np.ndarray
    replay_tip: np.ndarray
    logged_tip_desired: np.ndarray
    replay_tip_desired: np.ndarray
    logged_tip_error_mm: np.ndarray
    replay_tip_error_mm: np.ndarray
    logged_tip_error_max_mm: float
    source: str
    exact: bool = True
    kind: str = "telemanip run"
    redone: tuple[str, ...] = ()
    not_reproduced: tuple[str, ...] = ()
    configuration: dict = field(default_factory=dict)

    @property
    def tip_difference_mm(self) -> np.ndarray:
        """(n,) distance between replayed and logged tips [mm]."""
        return 1e3 * np.linalg.norm(self.replay_tip - self.logged_tip, axis=1)

    @property
    def tolerance_mm(self) -> np.ndarray:
        """(n,) the tip difference each instant may have [mm]: 0 if exact, else the two tip errors' sum."""
        if self.exact:
            return np.zeros(len(self.t))
        return self.logged_tip_error_mm + self.replay_tip_error_mm

    def comparison(self) -> ReplayComparison:
        """The summary: largest differences, tip errors, tolerance and verdict."""
        if len(self.t) == 0:
            raise ConfigurationError("the replay met none of the log's samples: nothing to compare")
        difference = self.tip_difference_mm
        desired = 1e3 * np.linalg.norm(self.replay_tip_desired - self.logged_tip_desired, axis=1)
        tolerance = self.tolerance_mm
        if self.exact:
            within = bool(np.array_equal(self.replay_q, self.logged_q))
        else:
            within = bool(np.all(difference <= tolerance + SAME_REFERENCE_MM) and desired.max() <= SAME_REFERENCE_MM)
        worst = int(np.argmax(difference))
        return ReplayComparison(
            samples=len(self.t),
            joint_difference_max_rad=float(np.abs(self.replay_q - self.logged_q).max()),
            tip_difference_max_mm=float(difference[worst]),
            tip_difference_rms_mm=float(np.sqrt(np.mean(difference**2))),
            desired_tip_difference_max_mm=float(desired.max()),
            logged_tip_error_max_mm=self.logged_tip_error_max_mm,
            replay_tip_error_max_mm=float(self.replay_tip_error_mm.max()),
            source=self.source,
            exact=self.exact,
            tolerance_max_mm=float(tolerance.max()),
            within_tolerance=within,
            worst_time_s=float(self.t[worst]),
            kind=self.kind,
            redone=self.redone,
            not_reproduced=self.not_reproduced,
        )


def compare_with_log(
    log: SessionLog,
    replay: SessionRecord,
    kinematics: TrocarKinematics,
    source: str,
    **details,
) -> ReplayRun:
    """Match a replay's recorded samples to the log's instants and compute what the comparison needs.

    Args:
        log: the session log.
        replay: the replay's own record (at the log's rate).
        kinematics: the robot and trocar (the replayed tips from the replayed joints).
        source: what was replayed.
        **details: further :class:`ReplayRun` fields (``exact``, ``kind``, ``redone``, ...).

    Raises:
        ConfigurationError: the replay's sample times do not meet the log's.
    """
    logged_t = log.times("/joint_states")
    index = np.searchsorted(replay.t, logged_t - 1e-9)
    keep = index < len(replay.t)
    matched = index[keep]
    if not np.allclose(replay.t[matched], logged_t[keep], atol=1e-9):
        raise ConfigurationError("the replay's sample times do not meet the log's (a different control period?)")
    replay_q = replay.q[matched]
    replay_tip = np.array([kinematics.tip_and_rcm(q)[0] for q in replay_q]).reshape(-1, 3)
    replay_desired = replay.tip_desired[matched]
    return ReplayRun(
        t=logged_t[keep],
        logged_q=log.column("/joint_states", "q")[keep],
        replay_q=replay_q,
        logged_tip=log.column("/tip", "tip")[keep],
        replay_tip=replay_tip,
        logged_tip_desired=log.column("/tip", "tip_desired")[keep],
        replay_tip_desired=replay_desired,
        logged_tip_error_mm=log.column("/tip", "tip_error_mm")[keep],
        replay_tip_error_mm=1e3 * np.linalg.norm(replay_tip - replay_desired, axis=1),
        logged_tip_error_max_mm=float(log.column("/tip", "tip_error_mm").max()),
        source=source,
        **details,
    )
