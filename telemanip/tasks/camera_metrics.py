"""How well the scope shows the instruments: the measures robotic endoscope holders are scored by.

Sampled at a steady rate (:meth:`CameraFollowMetrics.update`), from the true scope tip and the two
instrument tips (docs/task.md gives each definition, its threshold and its source):

* ``tools_in_view_fraction``: share of the time both tips are in the picture: in front of the
  camera, between its clipping planes, and inside the round field stop (radius one half height);
* ``midpoint_centred_fraction``: share of the time the tips' midpoint is within
  :data:`CENTRED_RADIUS` of the picture's centre (the camera-navigation task's 10 %);
* ``camera_moves``: separate motions of the scope: a motion starts when the scope tip's speed
  (over :data:`SPEED_WINDOW_S`) rises above :data:`MOVING_SPEED` after at least :data:`PAUSE_S` below it;
* ``camera_path_mm``: length of the scope tip's path while it moves (as above) [mm];
* the horizon tilt (:func:`~telemanip.tasks.trainer_metrics.horizon_tilt_deg`): its time mean and
  maximum [deg].
"""

from dataclasses import asdict, dataclass

import numpy as np

from telemanip.model.endoscope_camera import EndoscopeCamera
from telemanip.tasks.trainer_metrics import IDLE_SPEED, horizon_tilt_deg

#: The midpoint counts as centred within this distance of the centre [fraction of the half height].
CENTRED_RADIUS = 0.10
#: Above this scope tip speed the camera moves [m/s] (the trainer metrics' idle speed).
MOVING_SPEED = IDLE_SPEED
#: The speed is measured over this window [s] (the servo's micrometre hunting averages out).
SPEED_WINDOW_S = 0.05
#: A pause at least this long separates two camera motions [s].
PAUSE_S = 0.3
#: Thresholds the comparison judges by: the issue's 95 % in view, and the others' (docs/task.md).
TOOLS_IN_VIEW_PASS = 0.95


@dataclass(frozen=True)
class CameraFollowScore:
    """The measures of one run (docs/task.md).

    Attributes:
        duration_s: time sampled [s].
        tools_in_view_fraction: share of the time both tips were in the picture.
        midpoint_centred_fraction: share with their midpoint within 10 % of the centre.
        camera_moves: separate motions of the scope.
        camera_path_mm: length of the scope tip's path [mm].
        horizon_tilt_deg_mean: time mean of the picture's tilt from the cranial direction [deg].
        horizon_tilt_deg_max: its largest value [deg].
        worst_out_of_view_s: longest time a tip was out of the picture without a break [s].
    """

    duration_s: float
    tools_in_view_fraction: float
    midpoint_centred_fraction: float
    camera_moves: int
    camera_path_mm: float
    horizon_tilt_deg_mean: float
    horizon_tilt_deg_max: float
    worst_out_of_view_s: float

    def to_dict(self) -> dict:
        return asdict(self)

    def format(self) -> str:
        """One line with units."""
        return (
            f"tools in view {100 * self.tools_in_view_fraction:.1f} % (longest out {self.worst_out_of_view_s:.2f} s); "
            f"midpoint centred {100 * self.midpoint_centred_fraction:.1f} %; camera moves {self.camera_moves}, "
            f"path {self.camera_path_mm:.1f} mm; horizon tilt mean {self.horizon_tilt_deg_mean:.1f} deg, "
            f"max {self.horizon_tilt_deg_max:.1f} deg"
        )


class CameraFollowMetrics:
    """Accumulates the measures sample by sample.

    Args:
        camera: the scope's optics (field of view, clipping).
    """

    def __init__(self, camera: EndoscopeCamera) -> None:
        self.camera = camera
        self._t: float | None = None
        self.duration = 0.0
        self.in_view_time = 0.0
        self.centred_time = 0.0
        self.path = 0.0
        self.moves = 0
        self.tilt_integral = 0.0
        self.tilt_max = 0.0
        self._tips: list[tuple[float, np.ndarray]] = []  # the speed window's samples
        self._last_tip: np.ndarray | None = None
        self._moving = False
        self._still_since: float | None = -np.inf  # at rest before the first sample
        self._out_since: float | None = None
        self.worst_out = 0.0
        self._last_state: tuple[bool, bool, float] | None = None

    def in_view(self, camera_pose: np.ndarray, points: np.ndarray) -> np.ndarray:
        """(n,) bool: each point in front of the camera, between the clipping planes, inside the field stop."""
        xy, depth = self.camera.image_coordinates(camera_pose, points)
        radius = np.hypot(xy[:, 0], xy[:, 1])
        return (depth > self.camera.near) & (depth < self.camera.far) & (radius <= 1.0)

    def update(self, t: float, tip_pose: np.ndarray, left: np.ndarray, right: np.ndarray) -> tuple[bool, bool]:
        """One sample; returns (both tips in view, midpoint centred).

        Args:
            t: time [s].
            tip_pose: the scope's true 4x4 tip pose, trocar frame.
            left: one instrument tip [m].
            right: the other's [m].
        """
        camera_pose = self.camera.pose(tip_pose)
        midpoint = 0.5 * (np.asarray(left, float) + np.asarray(right, float))
        both = bool(self.in_view(camera_pose, np.stack([left, right])).all())
        xy, depth = self.camera.image_coordinates(camera_pose, midpoint)
        centred = bool(depth[0] > 0.0 and np.hypot(*xy[0]) <= CENTRED_RADIUS)
        tilt = horizon_tilt_deg(camera_pose)
        tilt = 0.0 if not np.isfinite(tilt) else tilt
        tip = np.asarray(tip_pose, float)[:3, 3].copy()
        if self._t is not None:
            dt = t - self._t
            was_both, was_centred, was_tilt = self._last_state
            # each sample's state holds until the next sample
            self.duration += dt
            self.in_view_time += dt * was_both
            self.centred_time += dt * was_centred
            self.tilt_integral += dt * was_tilt
        self.tilt_max = max(self.tilt_max, tilt)
        if self._note_motion(t, tip) and self._last_tip is not None:
            # only while it moves: at rest the servo loop's micrometre hunting would add up to millimetres
            self.path += float(np.linalg.norm(tip - self._last_tip))
        if both:
            self._out_since = None
        elif self._out_since is None:
            self._out_since = t
        if self._out_since is not None:
            self.worst_out = max(self.worst_out, t - self._out_since)
        self._t, self._last_tip, self._last_state = t, tip, (both, centred, tilt)
        return both, centred

    def _note_motion(self, t: float, tip: np.ndarray) -> bool:
        """Whether the scope moves now (and count a new motion's start)."""
        window = self._tips
        window.append((t, tip))
        while window and t - window[0][0] > SPEED_WINDOW_S + 1e-9:
            window.pop(0)
        if len(window) < 2 or window[-1][0] - window[0][0] < 0.5 * SPEED_WINDOW_S:
            return False
        speed = float(np.linalg.norm(window[-1][1] - window[0][1])) / (window[-1][0] - window[0][0])
        if speed > MOVING_SPEED:
            if not self._moving and (self._still_since is None or t - self._still_since >= PAUSE_S):
                self.moves += 1
            self._moving, self._still_since = True, None
        else:
            if self._moving or self._still_since is None:
                self._still_since = t
            self._moving = False
        return self._moving

    def score(self) -> CameraFollowScore:
        """The measures so far."""
        duration = self.duration
        share = (lambda time: time / duration) if duration > 0.0 else (lambda time: 0.0)
        return CameraFollowScore(
            duration_s=duration,
            tools_in_view_fraction=share(self.in_view_time),
            midpoint_centred_fraction=share(self.centred_time),
            camera_moves=self.moves,
            camera_path_mm=1e3 * self.path,
            horizon_tilt_deg_mean=share(self.tilt_integral),
            horizon_tilt_deg_max=self.tilt_max,
            worst_out_of_view_s=self.worst_out,
        )
