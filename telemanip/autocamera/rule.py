"""The autocamera's rule: from the two instrument tips and the scope's pose, where the scope should go next.

It starts from the published rule of the dVRK autocamera (Eslamian, Reisner, King and Pandya,
*Towards the Implementation of an Autonomous Camera Algorithm on the da Vinci Platform*, MMVR 2016;
and *Development and evaluation of an autonomous camera control algorithm on the da Vinci Surgical
System*, IJMRCAS 2020):

1. aim the camera at the midpoint of the two tool tips;
2. inside a dead zone around the picture's centre the camera does not move;
3. zoom (the viewing distance) from the tips' spread, so both stay in the picture;
4. zoom only while the tools are still (a moving pair would make the picture breathe);
5. keep the horizon level.

What is changed, and why (docs/autocamera.md measures each change against the rule without it):

* **hysteresis** (:attr:`AutoCameraSettings.recentre_to`): once the midpoint leaves the dead zone
  the camera recentres it fully, not just to the zone's edge; a midpoint that wanders near the
  edge would otherwise start a new small move each time it crosses it;
* **zoom out at once near the edge** (:attr:`AutoCameraSettings.edge`): the published rule waits
  for the tools to be still before it zooms; a tip that nears the field stop while the tools move
  apart would leave the picture first, so a tip beyond the edge radius zooms out without waiting;
* **a calm path**: the commanded tip moves towards its goal at most at :attr:`max_speed` with at
  most :attr:`max_acceleration` (a trapezoidal speed profile re-planned each update) rather than
  jumping to it: what a camera assistant does, and the scope's own speed cap (50 mm/s) then never
  acts.

Geometry (the API's frames, docs/api.md): positions in the trocar frame [m], origin at the scope's
incision point, x towards the patient's head; the scope pivots there, so for 0 deg optics the
camera looks along the shaft from the scope's tip, and centring a point X at distance w puts the
tip at ``X - w X / |X|``. Picture coordinates are fractions of the half height, x right, y up; the
round field stop's radius is one half height. This module is a client's: it imports nothing of
the engine, and it is the same whether the engine runs it or a program over the API does.
"""

import math
from dataclasses import dataclass

import numpy as np

#: Largest step of one command [m] (under the engine's 20 mm servo_cp jump, docs/api.md).
MAX_STEP = 0.019

#: When the commanded tip has run this far from the measured one, the next command starts from the
#: measured tip [m]: more than the surgeon's 2 Hz filter lags at the rule's 35 mm/s (about 6 mm), less
#: than the 20 mm the engine accepts in one setpoint.
RESYNC_M = 0.012

#: The patient's cranial direction in the trocar frame (the horizon is level when the picture's up is it).
CRANIAL = np.array([1.0, 0.0, 0.0])


@dataclass(frozen=True)
class AutoCameraSettings:
    """The rule's parameters.

    Attributes:
        field_of_view_deg: the scope's vertical field of view [deg] (the ECM's 70 deg).
        dead_zone: the midpoint may wander this far from the centre without a move [fraction of the half height].
        recentre_to: a recentre ends with the midpoint this close to the centre [fraction].
        edge: a tip farther than this from the centre zooms out at once [fraction] (0 or above 1: off).
        spread_fraction: the zoom puts the tips this far apart, as a fraction of the field stop's diameter.
        min_distance: nearest viewing distance of the midpoint [m].
        max_distance: farthest viewing distance [m].
        still_speed: both tips slower than this count as still [m/s].
        still_time: ... for this long before the rule zooms [s].
        zoom_tolerance: a zoom starts only for a change of viewing distance larger than this [m].
        max_speed: fastest the commanded tip moves [m/s].
        max_acceleration: its largest acceleration [m/s^2].
        max_roll_rate_deg: fastest the levelling rolls the picture [deg/s].
        level_tolerance_deg: a picture tilted more than this is levelled even when nothing else moves [deg].
        level_horizon: command the roll that keeps the picture's up towards the head.
        hysteresis: recentre fully (True), or only back to the dead zone's edge (the published rule).
        edge_zoom: zoom out at once when a tip nears the edge (True), or only when the tools are still.
        calm_path: limit speed and acceleration (True), or step to the goal at once (capped by the arm).
    """

    field_of_view_deg: float = 70.0
    dead_zone: float = 0.25
    recentre_to: float = 0.05
    edge: float = 0.75
    spread_fraction: float = 0.45
    min_distance: float = 0.045
    max_distance: float = 0.11
    still_speed: float = 0.005
    still_time: float = 0.5
    zoom_tolerance: float = 0.005
    max_speed: float = 0.035
    max_acceleration: float = 0.15
    max_roll_rate_deg: float = 15.0
    level_tolerance_deg: float = 3.0
    level_horizon: bool = True
    hysteresis: bool = True
    edge_zoom: bool = True
    calm_path: bool = True

    def __post_init__(self) -> None:
        checks = {
            "field_of_view_deg": 10.0 <= self.field_of_view_deg <= 120.0,
            "dead_zone": 0.0 < self.dead_zone < 1.0,
            "recentre_to": 0.0 < self.recentre_to <= self.dead_zone,
            "spread_fraction": 0.05 <= self.spread_fraction <= 0.95,
            "min_distance": 0.0 < self.min_distance < self.max_distance,
            "max_speed": 0.0 < self.max_speed <= 0.05,  # the master's speed cap
            "max_acceleration": self.max_acceleration > 0.0,
            "still_time": self.still_time >= 0.0,
        }
        bad = [name for name, ok in checks.items() if not ok]
        if bad:
            raise ValueError(f"autocamera setting {bad[0]} = {getattr(self, bad[0])!r} is out of range")


@dataclass(frozen=True)
class CameraCommand:
    """Where the rule sends the scope's tip now (a ``servo_cp``).

    Attributes:
        position: the tip target, trocar frame [m].
        orientation: the tip frame's quaternion (x, y, z, w) whose roll levels the horizon, or None.
        goal: where this move ends [m].
        reason: ``recentre``, ``zoom``, ``edge`` or ``level`` (a roll where the scope is).
    """

    position: np.ndarray
    orientation: np.ndarray | None
    goal: np.ndarray
    reason: str


def picture_coordinates(tip: np.ndarray, rotation: np.ndarray, points: np.ndarray, fov_deg: float) -> np.ndarray:
    """(n, 3): each point's picture x, y [fractions of the half height, y up] and depth along the view [m].

    For 0 deg optics the camera's axes are the tip frame's: x right, y down, z the view.
    """
    local = (np.asarray(points, float) - tip) @ rotation
    depth = local[:, 2]
    scale = 1.0 / (math.tan(math.radians(0.5 * fov_deg)) * np.where(depth > 1e-9, depth, np.nan))
    return np.array([local[:, 0] * scale, -local[:, 1] * scale, depth]).T


def _length(v: np.ndarray) -> float:
    """Euclidean length of a vector (``np.linalg.norm``'s sqrt of the dot product, without its checks)."""
    return math.sqrt(float(v @ v))


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors (``model.rotations.cross3``'s; the rule imports only the protocol)."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def level_rotation(shaft: np.ndarray, cranial: np.ndarray = CRANIAL) -> np.ndarray:
    """The tip frame along ``shaft`` whose picture's up is the cranial direction across the view."""
    z = shaft / _length(shaft)
    up = cranial - (cranial @ z) * z
    y = -up / _length(up)
    return np.array([_cross(y, z), y, z]).T


def quaternion_xyzw(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a rotation matrix (Shepperd's method, closed form)."""
    r = rotation
    trace = r[0, 0] + r[1, 1] + r[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s]
    else:
        i = int(np.argmax([r[0, 0], r[1, 1], r[2, 2]]))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        q = [0.0, 0.0, 0.0, (r[k, j] - r[j, k]) / s]
        q[i] = 0.25 * s
        q[j] = (r[j, i] + r[i, j]) / s
        q[k] = (r[k, i] + r[i, k]) / s
    return np.array(q)


class AutoCamera:
    """The rule's state between updates: call :meth:`update` at a steady rate (the engine's is 100 Hz).

    Args:
        settings: the rule's parameters.
    """

    def __init__(self, settings: AutoCameraSettings | None = None) -> None:
        self.settings = settings or AutoCameraSettings()
        self._target: np.ndarray | None = None  # the last commanded tip [m]
        self._velocity = np.zeros(3)  # its velocity [m/s]
        self._goal: np.ndarray | None = None
        self._reason = ""
        self._last: tuple[float, np.ndarray, np.ndarray] | None = None  # (t, left, right)
        self._still_since: float | None = None
        self._distance: float | None = None  # the viewing distance the rule keeps [m]

    def reset(self) -> None:
        """Forget the move in progress (the surgeon took the scope, or control changed)."""
        self._target, self._goal, self._velocity = None, None, np.zeros(3)
        self._distance = None

    def update(
        self, t: float, tip: np.ndarray, rotation: np.ndarray, left: np.ndarray, right: np.ndarray
    ) -> CameraCommand | None:
        """One update.

        Args:
            t: time [s].
            tip: the scope's measured tip, trocar frame [m].
            rotation: its tip frame (3x3, z along the view for 0 deg optics).
            left: one instrument's tip [m].
            right: the other's [m].

        Returns:
            The next ``servo_cp`` while a move is under way, else None (the scope holds).
        """
        s = self.settings
        left, right = np.asarray(left, float), np.asarray(right, float)
        midpoint = 0.5 * (left + right)
        seen = picture_coordinates(tip, rotation, np.stack([midpoint, left, right]), s.field_of_view_deg)
        dt = 1e-2 if self._last is None else min(0.1, max(1e-4, t - self._last[0]))
        still = self._note_stillness(t, left, right)
        depth = float(seen[0, 2])  # the midpoint's distance along the view now [m]
        if self._distance is None:
            self._distance = float(np.clip(depth, s.min_distance, s.max_distance))
        off_centre = math.hypot(seen[0, 0], seen[0, 1]) if depth > 0.0 else math.inf
        tips_out = max(math.hypot(*seen[i, :2]) if seen[i, 2] > 0.0 else math.inf for i in (1, 2))
        wanted = self._wanted_distance(tip, rotation, left, right)
        reason = None
        if s.edge_zoom and 0.0 < s.edge <= 1.0 and tips_out > s.edge and wanted > depth + s.zoom_tolerance:
            reason = "edge"  # a tip nears the field stop: zoom out now, moving or not
        elif still and abs(wanted - depth) > s.zoom_tolerance:
            reason = "zoom"
        elif off_centre > s.dead_zone or not s.min_distance - s.zoom_tolerance <= depth <= s.max_distance:
            reason = "recentre"  # off the centre, or the tools came too near or went too far
        elif s.level_horizon and self._goal is None and abs(self._tilt(rotation)) > math.radians(s.level_tolerance_deg):
            reason = "level"  # the view is where it should be, but tilted: roll it level where it is
        if reason is not None:
            if reason in ("edge", "zoom"):
                self._distance = wanted
            elif self._goal is None:
                self._distance = float(np.clip(depth, s.min_distance, s.max_distance))
            self._reason = reason
        if self._goal is None and reason is None:
            return None
        if reason == "level":
            if self._target is None or _length(self._target - tip) > RESYNC_M:
                self._target, self._velocity = np.asarray(tip, float).copy(), np.zeros(3)
            position = self._target.copy()
            rotation_next = self._towards_level(rotation, position, dt)
            return CameraCommand(position, quaternion_xyzw(rotation_next), position, "level")
        # re-aim each update while a move is under way: the tools may still be moving
        goal = midpoint - self._distance * midpoint / _length(midpoint)
        self._goal = goal
        if self._target is None or _length(self._target - tip) > RESYNC_M:
            # from where the scope is: no jump. Also when the arm's limits or the fixture held the scope back
            # from what was sent (seen in a session: commands 37 mm from the arm's target, refused)
            self._target, self._velocity = np.asarray(tip, float).copy(), np.zeros(3)
        position = self._step_towards(goal, dt)
        done_centre = off_centre <= (s.recentre_to if s.hysteresis else s.dead_zone)
        if done_centre and np.array_equal(position, goal) and not self._velocity.any():
            self._goal = None  # arrived: hold until the next trigger
        orientation = quaternion_xyzw(self._towards_level(rotation, position, dt)) if s.level_horizon else None
        return CameraCommand(position, orientation, goal, self._reason)

    @staticmethod
    def _tilt(rotation: np.ndarray, position: np.ndarray | None = None) -> float:
        """The picture's signed tilt from level about the view [rad] (``rotation``'s x carried to the shaft
        through ``position``; its own shaft if None)."""
        level = level_rotation(rotation[:, 2] if position is None else position)
        x = rotation[:, 0] - (rotation[:, 0] @ level[:, 2]) * level[:, 2]
        return math.atan2(float(_cross(level[:, 0], x) @ level[:, 2]), float(x @ level[:, 0]))

    def _towards_level(self, rotation: np.ndarray, position: np.ndarray, dt: float) -> np.ndarray:
        """The tip frame at ``position`` turned from the picture's tilt now towards level by at most
        :attr:`AutoCameraSettings.max_roll_rate` a second (a whole turn at once saturates the wrist)."""
        level = level_rotation(position)
        tilt = self._tilt(rotation, position)
        step = math.radians(self.settings.max_roll_rate_deg) * dt
        remaining = tilt - max(-step, min(step, tilt))
        c, s = math.cos(remaining), math.sin(remaining)
        return level @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def _note_stillness(self, t: float, left: np.ndarray, right: np.ndarray) -> bool:
        s = self.settings
        last = self._last
        self._last = (t, left, right)
        if last is None or t <= last[0]:
            return False
        dt = t - last[0]
        speed = max(_length(left - last[1]), _length(right - last[2])) / dt
        if speed > s.still_speed:
            self._still_since = None
        elif self._still_since is None:
            self._still_since = t
        return self._still_since is not None and t - self._still_since >= s.still_time

    def _wanted_distance(self, tip: np.ndarray, rotation: np.ndarray, left: np.ndarray, right: np.ndarray) -> float:
        """The viewing distance at which the tips' spread across the view fills :attr:`spread_fraction`."""
        s = self.settings
        view = rotation[:, 2]
        spread = right - left
        across = _length(spread - (spread @ view) * view)
        half_height = math.tan(math.radians(0.5 * s.field_of_view_deg))
        wanted = 0.5 * across / (s.spread_fraction * half_height)
        return float(np.clip(wanted, s.min_distance, s.max_distance))

    def _step_towards(self, goal: np.ndarray, dt: float) -> np.ndarray:
        """The commanded tip one update on, speed- and acceleration-limited (a re-planned trapezoid)."""
        s = self.settings
        if not s.calm_path:
            # the goal itself, but never beyond the arm's servo jump: the arm's own speed cap then acts
            offset = goal - self._target
            distance = _length(offset)
            self._target = goal.copy() if distance <= MAX_STEP else self._target + offset * (MAX_STEP / distance)
            return self._target.copy()
        offset = goal - self._target
        distance = _length(offset)
        if distance < 1e-9:
            self._velocity = np.zeros(3)
            return self._target.copy()
        direction = offset / distance
        # the fastest speed from which the goal can still be reached at the acceleration limit, in whole
        # updates (k steps of a dt each: a dt^2 k (k + 1) / 2 <= distance)
        a_dt = s.max_acceleration * dt
        stopping = a_dt * (math.sqrt(0.25 + 2.0 * distance / (a_dt * dt)) - 0.5)
        desired = direction * min(s.max_speed, stopping)
        change = desired - self._velocity
        norm = _length(change)
        limit = s.max_acceleration * dt
        if norm > limit:
            change *= limit / norm
        # arrive on this update when reaching the goal and stopping there stays within the acceleration
        arrive = offset / dt
        if _length(arrive - self._velocity) <= limit and _length(arrive) <= limit:
            self._target, self._velocity = goal.copy(), np.zeros(3)
            return self._target.copy()
        self._velocity = self._velocity + change
        self._target = self._target + self._velocity * dt
        return self._target.copy()
