"""Camera-navigation metrics of validated trainers, and the 0-100 score built on them.

Beside the time per target, path length, RCM error and hits that :mod:`telemanip.tasks.camera_navigation`
scores, trainers of endoscope handling score how the picture was held and how the scope moved
(DESIGN.md section 11):

* **optimal-view fraction**: the share of task time the current target sits within 10 % of
  the picture's centre at 40-60 mm (the %OSV of camera-navigation studies);
* **horizon tilt**: the angle of the picture's up direction from the patient's cranial
  direction, both seen in the image plane (SurRoL's MisOrient scores the camera's roll
  against the horizon), its time mean and its maximum [deg];
* **idle time**: time with the tip slower than 1 mm/s while no target is being held [s];
* **dimensionless jerk** of the tip path (Hogan & Sternad 2009):
  ``DJ = (D^3 / v_peak^2) * integral |d^3 p/dt^3|^2 dt`` over the movement's duration D, with
  v_peak the tip's peak speed. It does not depend on the path's size or speed; a single
  straight minimum-jerk movement gives 720 / 1.875^2 = 204.8, pauses and corrections raise it.
  The path is low-passed at :data:`JERK_CUTOFF_HZ` first: the arm's servo hunting (micrometres
  at tens of hertz) would otherwise dominate a third derivative. The measure is a movement's:
  D runs from the movement's start to its end (:func:`movement_span`), so rest before the first
  move and after the last is no part of it (arrests between moves are, as Hogan & Sternad
  intend). A record without movement (the filtered speed never above :data:`MOVEMENT_SPEED`)
  has none to measure: v_peak and the jerk integral both vanish, and the measure is undefined
  (NaN), not the 1e12 that servo noise divided by a near-zero peak speed gave.

:class:`TrainerMetrics` accumulates them sample by sample; :func:`trainer_score` judges each
against its pass threshold (:data:`THRESHOLDS`, sources in docs/task.md) and gives 0-100.
"""

from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, sosfiltfilt

#: The patient's cranial direction in the trocar frame (x towards the head, see telemanip.model.anatomy).
CRANIAL = np.array([1.0, 0.0, 0.0])

#: Below this tip speed the scope counts as idle [m/s].
IDLE_SPEED = 1e-3

#: Cutoff of the low-pass applied to the tip path before its jerk [Hz] (voluntary hand motion
#: lies below about 10 Hz; the servo's hunting and chattering lie above).
JERK_CUTOFF_HZ = 8.0

#: Rate the tip path is resampled at before filtering and differentiating [Hz].
JERK_RATE_HZ = 100.0

#: Filtered tip speed above which the scope counts as moving, for the jerk's movement span [m/s]:
#: the idle speed. At rest the realistic servo loop's filtered tip speed stays below 0.44 mm/s
#: (its median 0.005 mm/s; 61 s measured at home, docs/task.md).
MOVEMENT_SPEED = IDLE_SPEED


def horizon_tilt_deg(camera_pose: np.ndarray, cranial: np.ndarray = CRANIAL) -> float:
    """Angle between the picture's up direction and the cranial direction, in the image plane [deg].

    Args:
        camera_pose: 4x4 camera pose (OpenCV axes: x right, y down the image, z the view).
        cranial: the patient's cranial direction in the same frame.

    Returns:
        0 when the head is straight up in the picture, 180 when it is straight down; NaN when
        the camera looks along the cranial direction (no horizon to speak of).
    """
    rotation = np.asarray(camera_pose, float)[:3, :3]
    in_image = rotation.T @ np.asarray(cranial, float)  # cranial in camera axes
    x, y = float(in_image[0]), float(in_image[1])
    if np.hypot(x, y) < 1e-6:
        return float("nan")
    return float(np.degrees(np.arctan2(abs(x), -y)))  # up in the picture is -y


def movement_span(speed: np.ndarray, threshold: float = MOVEMENT_SPEED) -> tuple[int, int] | None:
    """Where a movement starts and ends in a speed profile, or None if it never moves.

    The movement runs from the speed minimum before its first sample above ``threshold`` to the
    minimum after its last one: a threshold alone would cut off the slow start and end of a smooth
    movement (the first and last 5 % of a minimum-jerk move of 25 mm/s peak lie below 1 mm/s),
    and the measure's D^3 would shrink by a quarter.

    Args:
        speed: (n,) speed between consecutive samples [m/s].
        threshold: speed above which it moves [m/s].

    Returns:
        (first, last) indices into ``speed``, inclusive.
    """
    moving = np.flatnonzero(speed > threshold)
    if len(moving) == 0:
        return None
    first, last = int(moving[0]), int(moving[-1])
    while first > 0 and speed[first - 1] < speed[first]:
        first -= 1
    while last < len(speed) - 1 and speed[last + 1] < speed[last]:
        last += 1
    return first, last


def dimensionless_jerk(t: np.ndarray, p: np.ndarray, cutoff_hz: float | None = JERK_CUTOFF_HZ) -> float:
    """Hogan & Sternad's dimensionless jerk of a sampled path's movement, ``(D^3 / v_peak^2) * int |p'''|^2 dt``.

    Args:
        t: (n,) increasing sample times [s].
        p: (n, 3) positions [m].
        cutoff_hz: low-pass cutoff applied first [Hz], None for none.

    Returns:
        The dimensionless jerk over the movement's span (:func:`movement_span`), D its duration;
        NaN with fewer than 8 samples or no movement.
    """
    t, p = np.asarray(t, float), np.asarray(p, float)
    if len(t) < 8 or t[-1] <= t[0]:
        return float("nan")
    dt = 1.0 / JERK_RATE_HZ
    grid = np.arange(t[0], t[-1] + 0.5 * dt, dt)
    path = np.column_stack([np.interp(grid, t, p[:, k]) for k in range(p.shape[1])])
    # padded with the path's ends at rest, so neither the filter nor the differences invent motion there
    pad = int(JERK_RATE_HZ)
    path = np.vstack([np.repeat(path[:1], pad, 0), path, np.repeat(path[-1:], pad, 0)])
    if cutoff_hz is not None:
        path = sosfiltfilt(butter(4, cutoff_hz, fs=JERK_RATE_HZ, output="sos"), path, axis=0)
    speed = np.linalg.norm(np.diff(path, axis=0), axis=1) / dt  # speed[k]: from sample k to k + 1
    span = movement_span(speed)
    if span is None:
        return float("nan")
    first, last = span  # the movement spans samples first .. last + 1
    # the central third difference (second order) at sample k: (p[k+2] - 2 p[k+1] + 2 p[k-1] - p[k-2]) / (2 dt^3)
    jerk = (path[4:] - 2.0 * path[3:-1] + 2.0 * path[1:-3] - path[:-4]) / (2.0 * dt**3)  # jerk[i]: sample i + 2
    inside = jerk[max(first - 2, 0) : max(last - 1, 0) + 1]
    duration = (last + 1 - first) * dt
    v_peak = float(speed[first : last + 1].max())
    return float(duration**3 / v_peak**2 * np.sum(inside**2) * dt)


class TrainerMetrics:
    """Optimal view, horizon tilt, idle time and the tip path, sample by sample.

    Each sample's state holds until the next one (a sample-and-hold integral over time).
    """

    def __init__(self) -> None:
        self.t: list[float] = []
        self.tip: list[np.ndarray] = []
        self.duration = 0.0
        self.optimal_time = 0.0
        self.idle_time = 0.0
        #: time idle without a break, up to the last sample [s]
        self.idle_run = 0.0
        self._tilt_integral = 0.0
        self._tilt_time = 0.0
        self.tilt_max = 0.0
        #: the horizon tilt at the first sample [deg] (NaN before it, or without a horizon): the max can
        #: be no smaller, whatever the path does next
        self.start_tilt = float("nan")
        self._last: tuple[float, np.ndarray, bool, float] | None = None
        #: the dimensionless jerk as :meth:`jerk` last computed it
        self.last_jerk = float("nan")

    def update(self, t: float, tip: np.ndarray, camera_pose: np.ndarray, optimal: bool, holding: bool) -> None:
        """One sample.

        Args:
            t: time [s].
            tip: tip position [m].
            camera_pose: 4x4 camera pose in the trocar frame.
            optimal: the current target is centred at the working distance now.
            holding: a target is being held now (its hold has started).
        """
        tip = np.array(tip, float)
        tilt = horizon_tilt_deg(camera_pose)
        if self._last is not None:
            t0, tip0, optimal0, tilt0 = self._last
            dt = t - t0
            if dt > 0.0:
                self.duration += dt
                self.optimal_time += dt * optimal0
                speed = float(np.linalg.norm(tip - tip0)) / dt
                idle = speed < IDLE_SPEED and not holding
                self.idle_time += dt * idle
                self.idle_run = self.idle_run + dt if idle else 0.0
                if np.isfinite(tilt0):
                    self._tilt_integral += dt * tilt0
                    self._tilt_time += dt
        if np.isfinite(tilt):
            self.tilt_max = max(self.tilt_max, tilt)
        if self._last is None:
            self.start_tilt = tilt
        self._last = (float(t), tip, bool(optimal), tilt)
        self.t.append(float(t))
        self.tip.append(tip)

    @property
    def optimal_view_fraction(self) -> float:
        """Share of the time with the current target in optimal view (0 before any time passed)."""
        return self.optimal_time / self.duration if self.duration > 0.0 else 0.0

    @property
    def tilt_mean(self) -> float:
        """Time mean of the horizon tilt [deg]."""
        return self._tilt_integral / self._tilt_time if self._tilt_time > 0.0 else 0.0

    def jerk(self) -> float:
        """Dimensionless jerk of the tip path so far."""
        self.last_jerk = dimensionless_jerk(np.array(self.t), np.array(self.tip)) if len(self.t) >= 8 else float("nan")
        return self.last_jerk


@dataclass(frozen=True)
class Threshold:
    """How one metric is judged.

    Attributes:
        key: the metric's key in the score.
        limit: the pass threshold.
        higher_is_better: whether passing means at least (True) or at most (False) ``limit``.
        zero_at: where its part of the 0-100 score reaches 0.
    """

    key: str
    limit: float
    higher_is_better: bool
    zero_at: float

    def passed(self, value: float) -> bool:
        """Whether ``value`` meets the threshold (NaN never does)."""
        if not np.isfinite(value):
            return False
        return value >= self.limit if self.higher_is_better else value <= self.limit

    def points(self, value: float) -> float:
        """0-1: 1 at or better than the threshold, falling linearly to 0 at ``zero_at``."""
        if not np.isfinite(value):
            return 0.0
        if self.passed(value):
            return 1.0
        return float(np.clip((value - self.zero_at) / (self.limit - self.zero_at), 0.0, 1.0))


#: The pass thresholds (their sources and which are this project's choice: docs/task.md).
THRESHOLDS = (
    Threshold("completed_fraction", 1.0, True, 0.0),
    Threshold("optimal_view_fraction", 0.5, True, 0.0),
    Threshold("horizon_tilt_deg_mean", 10.0, False, 45.0),
    Threshold("horizon_tilt_deg_max", 30.0, False, 90.0),
    Threshold("idle_fraction", 0.25, False, 1.0),
    Threshold("dimensionless_jerk", 1.3e7, False, 1.3e9),  # twice the scripted smooth visit (docs/task.md)
)


def trainer_score(values: dict[str, float]) -> tuple[float, dict[str, bool]]:
    """The 0-100 score: the mean of each metric's points, and which metrics passed.

    Args:
        values: every key of :data:`THRESHOLDS` (the jerk on a log scale, see :class:`Threshold`).
    """
    points, passed = [], {}
    for threshold in THRESHOLDS:
        value = float(values[threshold.key])
        if threshold.key == "dimensionless_jerk" and np.isfinite(value) and value > 0.0:
            # jerk spans decades: judged on its logarithm
            log = Threshold(threshold.key, np.log10(threshold.limit), False, np.log10(threshold.zero_at))
            points.append(log.points(np.log10(value)))
        else:
            points.append(threshold.points(value))
        passed[threshold.key] = threshold.passed(value)
    return 100.0 * float(np.mean(points)), passed


def score_ceiling(start_tilt_deg: float) -> float:
    """The best 0-100 score a run can reach from a start whose horizon is tilted ``start_tilt_deg`` [deg].

    The maximum tilt is at least the first sample's, whatever follows; every other metric can
    pass on some path (levelling takes a second or two, so the mean can). A start tilted beyond
    the maximum's threshold caps the score below 100 for every path.
    """
    ideal = {threshold.key: threshold.limit for threshold in THRESHOLDS}
    if np.isfinite(start_tilt_deg):
        ideal["horizon_tilt_deg_max"] = max(ideal["horizon_tilt_deg_max"], float(start_tilt_deg))
    return trainer_score(ideal)[0]
