"""A camera-navigation task, as in laparoscopic trainers: bring numbered targets to the centre of the view.

Numbered targets sit on the anatomy. In order, the user brings each into the centre of
the endoscope picture (within ``centre_tolerance`` of the image centre, as a fraction
of the half height) at a working distance (``distance_range`` from the camera) and
holds it there for ``hold_time``. Leaving the condition restarts that target's hold.

Three rules keep the score honest:

* **no credit before the first move**: until the scope has moved ``first_move`` (the tip, or
  the picture's centre at 50 mm, which a roll of angled optics swings) from where it was when
  the task started, no target counts as centred. A target an earlier click had already centred
  is not done 1 s after the start;
* **assisted moves are counted**: a move the app made for the user (a click that aimed the
  scope, :meth:`CameraNavigationTask.note_assisted_move`) is counted, and the score says so;
* **a task left alone ends**: after ``idle_timeout`` idle without a break (the trainer metrics'
  idle: slower than 1 mm/s, no hold) the task times out, its figures those of that moment.

The score: the time per target (from the start, or from the previous target's
completion, to this one's), the tip's path length, the largest RCM error, and how often
the virtual fixture and the limits started acting. The app and ``telemanip task``
use the same :class:`CameraNavigationTask`; :func:`score_path` runs a recorded master
path headless through the live teleoperation pipeline (tremor filter, fixture, trocar
IK, law, plant) and scores it.
"""

from dataclasses import asdict, dataclass, field

import numpy as np

from telemanip.errors import ConfigurationError
from telemanip.model.endoscope_camera import EndoscopeCamera
from telemanip.model.task_targets import TaskTarget
from telemanip.tasks.trainer_metrics import THRESHOLDS, TrainerMetrics, score_ceiling, trainer_score


@dataclass(frozen=True)
class TaskCriteria:
    """When a target counts as centred and held.

    Attributes:
        centre_tolerance: largest distance from the image centre, fraction of the half height.
        distance_range: (nearest, farthest) distance from the camera to the target [m].
        hold_time: how long the condition must hold without a break [s].
        first_move: how far the tip or the picture's centre at 50 mm must move from where they
            were at the start before any target counts [m] (1 mm: 35 times the 0.029 mm the
            realistic servo loop's tip wanders at rest in a minute, docs/task.md).
        idle_timeout: idle time without a break that ends the task [s].
    """

    centre_tolerance: float = 0.10
    distance_range: tuple[float, float] = (0.040, 0.060)
    hold_time: float = 1.0
    first_move: float = 0.001
    idle_timeout: float = 60.0

    def __post_init__(self) -> None:
        low, high = self.distance_range
        if not (
            0.0 < self.centre_tolerance <= 1.0
            and 0.0 < low < high
            and self.hold_time > 0.0
            and self.first_move > 0.0
            and self.idle_timeout > 0.0
        ):
            raise ConfigurationError(
                f"task criteria {self!r} need 0 < tolerance <= 1, 0 < near < far, hold > 0, first move > 0 "
                "and idle timeout > 0"
            )


@dataclass(frozen=True)
class TaskScore:
    """The result of a camera-navigation run.

    Attributes:
        targets: number of targets.
        completed: targets done.
        target_times_s: time spent on each completed target [s].
        total_time_s: time from the start to the last completion (or to the last sample) [s].
        path_length_mm: length of the tip's path [mm].
        max_rcm_error_mm: largest RCM error [mm].
        fixture_hits: times the virtual fixture started acting.
        limit_hits: times a master, trocar or roll limit started acting.
        optimal_view_fraction: share of the task time with the current target in optimal view.
        horizon_tilt_deg_mean: time mean of the picture's tilt from the cranial direction [deg].
        horizon_tilt_deg_max: its largest value [deg].
        idle_time_s: time with the tip slower than 1 mm/s while no target was held [s].
        dimensionless_jerk: Hogan & Sternad's dimensionless jerk of the tip path's movement (NaN
            without movement).
        score: 0-100, each metric judged by its threshold (:mod:`telemanip.tasks.trainer_metrics`).
        passed: per metric, whether it met its pass threshold.
        timed_out: the task ended idle (see :class:`TaskCriteria`).
        assisted_moves: moves the app made for the user (clicks that aimed the scope).
        start_tilt_deg: the horizon tilt when the task started [deg] (NaN without a sample).
        score_ceiling: the best score any path can reach from that start (0-100,
            :func:`~telemanip.tasks.trainer_metrics.score_ceiling`): below 100 when the start's
            tilt already fails the maximum's threshold.
    """

    targets: int
    completed: int
    target_times_s: list[float] = field(default_factory=list)
    total_time_s: float = 0.0
    path_length_mm: float = 0.0
    max_rcm_error_mm: float = 0.0
    fixture_hits: int = 0
    limit_hits: int = 0
    optimal_view_fraction: float = 0.0
    horizon_tilt_deg_mean: float = 0.0
    horizon_tilt_deg_max: float = 0.0
    idle_time_s: float = 0.0
    dimensionless_jerk: float = float("nan")
    score: float = 0.0
    passed: dict[str, bool] = field(default_factory=dict)
    timed_out: bool = False
    assisted_moves: int = 0
    start_tilt_deg: float = float("nan")
    score_ceiling: float = 100.0

    @property
    def finished(self) -> bool:
        """Every target done."""
        return self.completed == self.targets

    def to_dict(self) -> dict:
        """JSON-ready record (a jerk not measured yet is null)."""
        record = {**asdict(self), "finished": self.finished}
        for key in ("dimensionless_jerk", "start_tilt_deg"):
            if not np.isfinite(record[key]):
                record[key] = None
        return record

    def format(self) -> str:
        """A readable summary with units."""
        times = ", ".join(f"{i + 1}: {t:.2f} s" for i, t in enumerate(self.target_times_s)) or "none"
        return (
            f"targets {self.completed}/{self.targets} ({times}); total {self.total_time_s:.2f} s; "
            f"path {self.path_length_mm:.1f} mm; max RCM error {self.max_rcm_error_mm:.3f} mm; "
            f"fixture hits {self.fixture_hits}; limit hits {self.limit_hits}"
        )

    def format_ceiling(self) -> str:
        """What the score shows when the start caps it: one line, or "" when any score is within reach."""
        if self.score_ceiling >= 100.0 - 1e-9:
            return ""
        limit = next(t.limit for t in THRESHOLDS if t.key == "horizon_tilt_deg_max")
        return (
            f"best score from this start {self.score_ceiling:.0f}/100: the horizon was tilted "
            f"{self.start_tilt_deg:.0f} deg when the task started, so no path keeps its max within {limit:g} deg "
            "(level it before starting)"
        )

    def format_trainer(self) -> str:
        """The trainer metrics and the score, each failed one marked with a cross."""

        def mark(key: str) -> str:
            return "" if self.passed.get(key, True) else " \u2717"

        jerk = f"{self.dimensionless_jerk:.3g}" if np.isfinite(self.dimensionless_jerk) else "- (no movement)"
        assisted = (
            f"; assisted: {self.assisted_moves} click{'s' if self.assisted_moves != 1 else ''} aimed the scope "
            "(not a trainer score)"
            if self.assisted_moves
            else ""
        )
        return (
            f"score {self.score:.0f}/100; optimal view {100 * self.optimal_view_fraction:.0f} %"
            f"{mark('optimal_view_fraction')}; horizon tilt mean {self.horizon_tilt_deg_mean:.1f} deg"
            f"{mark('horizon_tilt_deg_mean')}, max {self.horizon_tilt_deg_max:.1f} deg{mark('horizon_tilt_deg_max')}; "
            f"idle {self.idle_time_s:.1f} s of {self.total_time_s:.1f} s{mark('idle_fraction')}; "
            f"jerk {jerk}{mark('dimensionless_jerk')}{assisted}"
        )


class CameraNavigationTask:
    """Scores a run sample by sample (call :meth:`update` at a steady rate, e.g. 100 Hz).

    Args:
        targets: the numbered targets, in order.
        camera: the endoscope's optics.
        criteria: centring, distance and hold.
    """

    def __init__(self, targets: list[TaskTarget], camera: EndoscopeCamera, criteria: TaskCriteria | None = None):
        if not targets:
            raise ConfigurationError("a camera-navigation task needs at least one target")
        self.targets = list(targets)
        self.camera = camera
        self.criteria = criteria or TaskCriteria()
        self.current = 0
        self.target_times: list[float] = []
        self._start: float | None = None
        self._last_done = 0.0
        self._hold_start: float | None = None
        self._last_tip: np.ndarray | None = None
        self._last_t = 0.0
        self.path_length = 0.0
        self.max_rcm_error = 0.0
        self.fixture_hits = 0
        self.limit_hits = 0
        self._fixture_was = False
        self._limits_were = False
        self.metrics = TrainerMetrics()
        #: the scope has moved since the start (no target counts before)
        self.moved = False
        self._start_pose: tuple[np.ndarray, np.ndarray] | None = None  # (tip, picture centre at 50 mm) [m]
        #: the task ended idle (:attr:`TaskCriteria.idle_timeout`)
        self.timed_out = False
        #: moves the app made for the user (clicks that aimed the scope)
        self.assisted_moves = 0

    @property
    def finished(self) -> bool:
        """Every target done."""
        return self.current >= len(self.targets)

    @property
    def ended(self) -> bool:
        """Every target done, or timed out."""
        return self.finished or self.timed_out

    def note_assisted_move(self) -> None:
        """The app moved the scope for the user (a click aimed it): counted, and said in the score."""
        self.assisted_moves += 1

    def _note_motion(self, tip: np.ndarray, camera_pose: np.ndarray) -> None:
        """Whether the scope has moved ``first_move`` since the start (the tip, or the view's centre)."""
        centre = self.camera.picture_centre(camera_pose, float(np.mean(self.criteria.distance_range)))
        if self._start_pose is None:
            self._start_pose = (tip.copy(), centre)
            return
        tip0, centre0 = self._start_pose
        reach = max(float(np.linalg.norm(tip - tip0)), float(np.linalg.norm(centre - centre0)))
        self.moved = reach >= self.criteria.first_move

    def is_centred(self, tip_pose: np.ndarray, target: TaskTarget) -> bool:
        """The target sits within the centre tolerance and the distance range of the camera."""
        camera_pose = self.camera.pose(tip_pose)
        xy, depth = self.camera.image_coordinates(camera_pose, target.position)
        distance = float(np.linalg.norm(target.position - camera_pose[:3, 3]))
        low, high = self.criteria.distance_range
        return bool(depth[0] > 0.0 and np.hypot(*xy[0]) <= self.criteria.centre_tolerance and low <= distance <= high)

    def update(
        self,
        t: float,
        tip_pose: np.ndarray,
        rcm_error: float,
        fixture_acting: bool = False,
        limits_acting: bool = False,
    ) -> None:
        """One sample of the run.

        Args:
            t: time [s].
            tip_pose: 4x4 pose of the scope's tip in the trocar frame (z out of the scope).
            rcm_error: RCM error at this sample [m].
            fixture_acting: the virtual fixture moves the target now.
            limits_acting: a master, trocar or roll limit moves the target now.
        """
        if self.timed_out:
            return  # its figures stay those of the time-out
        if self._start is None:
            self._start = self._last_done = t
        tip = np.asarray(tip_pose, float)[:3, 3]
        if self._last_tip is not None:
            self.path_length += float(np.linalg.norm(tip - self._last_tip))
        self._last_tip = tip.copy()
        self._last_t = t
        self.max_rcm_error = max(self.max_rcm_error, float(rcm_error))
        self.fixture_hits += bool(fixture_acting and not self._fixture_was)
        self.limit_hits += bool(limits_acting and not self._limits_were)
        self._fixture_was, self._limits_were = bool(fixture_acting), bool(limits_acting)
        if self.finished:
            return
        camera_pose = self.camera.pose(tip_pose)
        if not self.moved:
            self._note_motion(tip, camera_pose)
        # before the first move nothing is centred: a target centred beforehand is not the user's doing
        centred = self.moved and self.is_centred(tip_pose, self.targets[self.current])
        if not centred:
            self._hold_start = None
        elif self._hold_start is None:
            self._hold_start = t
        # the metrics see this sample's state (held until the next sample), before a completion moves on
        self.metrics.update(t, tip, camera_pose, centred, self._hold_start is not None)
        if centred and t - self._hold_start >= self.criteria.hold_time - 1e-9:
            self.target_times.append(t - self._last_done)
            self._last_done = t
            self._hold_start = None
            self.current += 1
        elif self.metrics.idle_run >= self.criteria.idle_timeout - 1e-9:
            self.timed_out = True

    def score(self, jerk: bool = True) -> TaskScore:
        """The score so far.

        Args:
            jerk: compute the dimensionless jerk now (a filter over the whole path: the app asks
                for it a few times a second, not at every sample); if False, the last one computed.
        """
        start = self._start if self._start is not None else 0.0
        end = self._last_done if self.finished else self._last_t
        metrics = self.metrics
        values = {
            "completed_fraction": self.current / len(self.targets),
            "optimal_view_fraction": metrics.optimal_view_fraction,
            "horizon_tilt_deg_mean": metrics.tilt_mean,
            "horizon_tilt_deg_max": metrics.tilt_max,
            "idle_fraction": metrics.idle_time / metrics.duration if metrics.duration > 0.0 else 0.0,
            "dimensionless_jerk": metrics.jerk() if jerk else metrics.last_jerk,
        }
        score, passed = trainer_score(values)
        return TaskScore(
            targets=len(self.targets),
            completed=self.current,
            target_times_s=list(self.target_times),
            total_time_s=end - start,
            path_length_mm=1e3 * self.path_length,
            max_rcm_error_mm=1e3 * self.max_rcm_error,
            fixture_hits=self.fixture_hits,
            limit_hits=self.limit_hits,
            optimal_view_fraction=values["optimal_view_fraction"],
            horizon_tilt_deg_mean=values["horizon_tilt_deg_mean"],
            horizon_tilt_deg_max=values["horizon_tilt_deg_max"],
            idle_time_s=metrics.idle_time,
            dimensionless_jerk=values["dimensionless_jerk"],
            score=score,
            passed=passed,
            timed_out=self.timed_out,
            assisted_moves=self.assisted_moves,
            start_tilt_deg=metrics.start_tilt,
            score_ceiling=score_ceiling(metrics.start_tilt),
        )
