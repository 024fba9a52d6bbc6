"""Tip trajectories in the trocar frame: the paper's circle, minimum-jerk moves, replayed paths.

Every trajectory answers ``sample(t) -> (p, v, a)``: tip position [m], velocity
[m/s] and acceleration [m/s^2] in the trocar frame, smooth enough (C^2) that the
joint reference derived from it has no spikes.
"""

import csv
import math
from abc import ABC, abstractmethod
from pathlib import Path

import numpy as np

from telemanip.errors import ConfigurationError


class TipTrajectory(ABC):
    """A smooth tip path in the trocar frame."""

    @abstractmethod
    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tip position [m], velocity [m/s] and acceleration [m/s^2] at time ``t`` [s]."""

    @property
    def duration(self) -> float:
        """Natural length of the trajectory [s]; ``inf`` for a periodic one."""
        return math.inf

    def describe(self) -> dict:
        """The parameters, for run records."""
        return {"kind": type(self).__name__}


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise ConfigurationError(message)


def _finite_positive(name: str, value: float, unit: str) -> float:
    value = float(value)
    _require(math.isfinite(value) and value > 0.0, f"{name} {value!r} {unit} must be positive and finite")
    return value


class CircleTrajectory(TipTrajectory):
    """The paper's experiment: a circle in the plane normal to the trocar axis.

    The tip starts at rest at (R, 0, d); the angular speed rises from 0 to 2 pi / P
    along a quintic smoothstep over ``ramp_time``, so position, velocity and
    acceleration are continuous (C^2) from the first instant.

    Args:
        radius: circle radius R [m].
        period: time of one revolution at full speed P [s].
        depth: insertion depth d, the distance of the circle's plane from the trocar [m].
        ramp_time: duration of the speed ramp-up [s]; 0 starts at full speed.
    """

    def __init__(self, radius: float = 0.020, period: float = 4.0, depth: float = 0.100, ramp_time: float = 1.0):
        self.radius = _finite_positive("radius", radius, "m")
        self.period = _finite_positive("period", period, "s")
        self.depth = _finite_positive("depth", depth, "m")
        ramp_time = float(ramp_time)
        _require(math.isfinite(ramp_time) and ramp_time >= 0.0, f"ramp_time {ramp_time!r} s must be >= 0")
        self.ramp_time = ramp_time
        self.omega = 2.0 * math.pi / self.period

    def _phase(self, t: float) -> tuple[float, float, float]:
        """Angle [rad], angular speed [rad/s] and angular acceleration [rad/s^2]."""
        T = self.ramp_time
        if t <= 0.0:
            return 0.0, 0.0, 0.0
        if t >= T:
            return self.omega * (t - 0.5 * T), self.omega, 0.0
        x = t / T
        # speed follows the smoothstep 10x^3 - 15x^4 + 6x^5; the angle is its integral.
        angle = self.omega * T * (2.5 * x**4 - 3.0 * x**5 + x**6)
        speed = self.omega * (10.0 * x**3 - 15.0 * x**4 + 6.0 * x**5)
        accel = self.omega / T * (30.0 * x**2 - 60.0 * x**3 + 30.0 * x**4)
        return angle, speed, accel

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        angle, speed, accel = self._phase(t)
        c, s = math.cos(angle), math.sin(angle)
        R = self.radius
        p = np.array([R * c, R * s, self.depth])
        v = np.array([-R * s * speed, R * c * speed, 0.0])
        a = np.array([-R * s * accel - R * c * speed**2, R * c * accel - R * s * speed**2, 0.0])
        return p, v, a

    def describe(self) -> dict:
        return {
            "kind": "circle",
            "radius_m": self.radius,
            "period_s": self.period,
            "depth_m": self.depth,
            "ramp_time_s": self.ramp_time,
        }


def minimum_jerk(s: float) -> tuple[float, float, float]:
    """Minimum-jerk profile 10s^3 - 15s^4 + 6s^5 and its first two derivatives in s, for s in [0, 1]."""
    if s <= 0.0:
        return 0.0, 0.0, 0.0
    if s >= 1.0:
        return 1.0, 0.0, 0.0
    return (
        10.0 * s**3 - 15.0 * s**4 + 6.0 * s**5,
        30.0 * s**2 - 60.0 * s**3 + 30.0 * s**4,
        60.0 * s - 180.0 * s**2 + 120.0 * s**3,
    )


class MinimumJerkTrajectory(TipTrajectory):
    """A straight point-to-point move with the minimum-jerk profile, at rest at both ends.

    Args:
        start: start point, trocar frame [m].
        goal: end point, trocar frame [m].
        move_time: duration of the move [s].
        start_time: time the move begins [s]; the tip waits at ``start`` before it.
    """

    def __init__(self, start: np.ndarray, goal: np.ndarray, move_time: float, start_time: float = 0.0):
        self.start = np.asarray(start, float)
        self.goal = np.asarray(goal, float)
        for name, point in (("start", self.start), ("goal", self.goal)):
            _require(point.shape == (3,) and np.all(np.isfinite(point)), f"{name} {point!r} must be 3 finite numbers")
        self.move_time = _finite_positive("move_time", move_time, "s")
        self.start_time = float(start_time)

    @property
    def duration(self) -> float:
        return self.start_time + self.move_time

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        T = self.move_time
        s, ds, dds = minimum_jerk((t - self.start_time) / T)
        delta = self.goal - self.start
        return self.start + s * delta, delta * (ds / T), delta * (dds / T**2)

    def describe(self) -> dict:
        return {
            "kind": "minimum_jerk",
            "start_m": self.start.tolist(),
            "goal_m": self.goal.tolist(),
            "move_time_s": self.move_time,
            "start_time_s": self.start_time,
        }


def _clamped_cubic_spline_second_derivatives(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Second derivatives at the knots of the C^2 cubic spline with zero end slopes.

    Args:
        t: (n,) strictly increasing knot times [s].
        y: (n, k) knot values.

    Returns:
        (n, k) second derivatives at the knots.
    """
    n = len(t)
    h = np.diff(t)
    # Tridiagonal system of the clamped spline (first derivative 0 at both ends),
    # solved by the Thomas algorithm: recorded paths can hold 10^5 samples.
    lower = np.zeros(n)
    diag = np.empty(n)
    upper = np.zeros(n)
    rhs = np.empty_like(y)
    slopes = np.diff(y, axis=0) / h[:, None]
    diag[0], upper[0], rhs[0] = 2.0 * h[0], h[0], 6.0 * slopes[0]
    diag[-1], lower[-1], rhs[-1] = 2.0 * h[-1], h[-1], -6.0 * slopes[-1]
    lower[1:-1], diag[1:-1], upper[1:-1] = h[:-1], 2.0 * (h[:-1] + h[1:]), h[1:]
    rhs[1:-1] = 6.0 * (slopes[1:] - slopes[:-1])
    for i in range(1, n):
        factor = lower[i] / diag[i - 1]
        diag[i] -= factor * upper[i - 1]
        rhs[i] -= factor * rhs[i - 1]
    second = np.empty_like(y)
    second[-1] = rhs[-1] / diag[-1]
    for i in range(n - 2, -1, -1):
        second[i] = (rhs[i] - upper[i] * second[i + 1]) / diag[i]
    return second


def read_text_file(path: str | Path, what: str) -> str:
    """A text file's content, or a ConfigurationError naming ``what`` and the path (missing, unreadable)."""
    path = Path(path)
    try:
        return path.read_text()
    except FileNotFoundError:
        raise ConfigurationError(f"{what} {str(path)!r} does not exist") from None
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigurationError(f"{what} {str(path)!r} cannot be read: {error}") from None


#: The path CSV's header: time [s] and the tip target [m, trocar frame].
PATH_HEADER = ("t", "x", "y", "z")

#: ... with the scope's roll about its shaft [rad] (the master handle's rotation).
PATH_HEADER_WITH_ROLL = (*PATH_HEADER, "roll")


def _spline_value(times: np.ndarray, values: np.ndarray, second: np.ndarray, t: float) -> np.ndarray:
    """A clamped cubic spline's value at ``t`` (held at the ends).

    Args:
        times: (n,) knot times [s].
        values: (n, k) knot values.
        second: (n, k) second derivatives at the knots (:func:`_clamped_cubic_spline_second_derivatives`).
        t: time [s].
    """
    if t <= times[0]:
        return values[0].copy()
    if t >= times[-1]:
        return values[-1].copy()
    i = int(np.searchsorted(times, t, side="right")) - 1
    h = times[i + 1] - times[i]
    a = (times[i + 1] - t) / h
    b = 1.0 - a
    return a * values[i] + b * values[i + 1] + ((a**3 - a) * second[i] + (b**3 - b) * second[i + 1]) * h**2 / 6.0


def read_csv_rows(text: str, header: tuple[str, ...], source: str) -> np.ndarray:
    """The numeric rows of a CSV text under its header line, checked: ``(n, len(header))``.

    Messages name the line and the problem, never the content (an uploaded file may be
    anything; its text is not repeated back to whoever reads the message). Blank lines are skipped.

    Args:
        text: the CSV text.
        header: the column names the first line must hold (case and spaces ignored).
        source: how messages name it, e.g. ``path file 'a.csv'``.

    Raises:
        ConfigurationError: empty, a wrong header, a row of the wrong length, a value not numeric,
            or NaN/inf.
    """
    rows = list(csv.reader(text.splitlines()))
    _require(len(rows) > 0, f"{source} is empty")
    found = [cell.strip().lower() for cell in rows[0]]
    _require(found == list(header), f"{source}: the first line must be the header {','.join(header)}")
    values = []
    for number, row in enumerate(rows[1:], start=2):
        if not row or all(not cell.strip() for cell in row):
            continue
        _require(len(row) == len(header), f"{source} line {number}: expected {len(header)} values, got {len(row)}")
        try:
            values.append([float(cell) for cell in row])
        except ValueError:
            raise ConfigurationError(f"{source} line {number}: a value is not numeric") from None
    data = np.array(values, float).reshape(-1, len(header))
    bad = np.flatnonzero(~np.all(np.isfinite(data), axis=1))
    _require(bad.size == 0, f"{source}: row {bad[0] + 1 if bad.size else 0} holds NaN or inf")
    return data


class PathTrajectory(TipTrajectory):
    """Replay of a recorded master path, interpolated by a C^2 cubic spline.

    The spline passes through every sample and has zero velocity at both ends, so the
    tip starts and stops at rest. Before the first sample and after the last the tip
    holds still.

    A path may also carry the scope's roll about its shaft (the master handle's rotation,
    a fifth CSV column ``roll``): :meth:`roll_at` gives it on a spline of its own, relative to
    the first sample's. :meth:`sample` stays the tip's alone; the readers that drive the
    scope's roll (``telemanip task``) ask for it.

    Args:
        times: (n,) strictly increasing sample times [s], n >= 2.
        points: (n, 3) tip positions in the trocar frame [m].
        source: where the samples came from, for messages.
        rolls: (n,) roll about the shaft at each sample [rad] (right-handed about the tip's z axis,
            out of the scope), or None for a path without roll.
    """

    def __init__(self, times: np.ndarray, points: np.ndarray, source: str = "path", rolls: np.ndarray | None = None):
        t = np.asarray(times, float)
        p = np.asarray(points, float)
        _require(t.ndim == 1 and len(t) >= 2, f"{source}: a path needs at least 2 samples, got {len(t)}")
        _require(p.shape == (len(t), 3), f"{source}: points must be (n, 3), got {p.shape}")
        columns = [t, p] if rolls is None else [t, p, np.asarray(rolls, float)]
        _require(rolls is None or columns[2].shape == t.shape, f"{source}: rolls must be (n,), one per sample")
        bad = np.flatnonzero(~np.all(np.isfinite(np.column_stack(columns)), axis=1))
        _require(bad.size == 0, f"{source}: sample {bad[0] + 1 if bad.size else 0} is not finite (NaN or inf)")
        steps = np.diff(t)
        back = np.flatnonzero(steps <= 0.0)
        _require(back.size == 0, f"{source}: times must increase; sample {back[0] + 2 if back.size else 0} does not")
        self.source = source
        self.times = t
        self.points = p
        self._second = _clamped_cubic_spline_second_derivatives(t, p)
        #: (n,) roll at each sample relative to the first's [rad], or None
        self.rolls = None if rolls is None else columns[2] - columns[2][0]
        self._roll_second = None if rolls is None else _clamped_cubic_spline_second_derivatives(t, self.rolls[:, None])

    @classmethod
    def from_csv(cls, path: str | Path) -> "PathTrajectory":
        """Read ``t,x,y,z`` (or ``t,x,y,z,roll``) rows (seconds, metres, trocar frame, radians) with a header line.

        Raises:
            ConfigurationError: the file is missing, unreadable, malformed or holds NaN.
        """
        return cls.from_text(read_text_file(path, "path file"), f"path file {str(path)!r}")

    @classmethod
    def from_text(cls, text: str, source: str = "path") -> "PathTrajectory":
        """Parse ``t,x,y,z`` rows (seconds, metres, trocar frame) under a header line, or ``t,x,y,z,roll``.

        Messages name the line and the problem, never the content (an uploaded file may be
        anything; its text is not repeated back to whoever reads the message).

        Args:
            text: the CSV text.
            source: how messages name it, e.g. ``path file 'a.csv'``.

        Raises:
            ConfigurationError: malformed, too short, not increasing, or holding NaN/inf.
        """
        first = next(iter(text.splitlines()), "")  # the header line, as read_csv_rows reads it
        with_roll = [cell.strip().lower() for cell in first.split(",")] == list(PATH_HEADER_WITH_ROLL)
        data = read_csv_rows(text, PATH_HEADER_WITH_ROLL if with_roll else PATH_HEADER, source)
        times = data[:, 0] - data[0, 0] if len(data) else data[:, 0]
        return cls(times, data[:, 1:4], source=source, rolls=data[:, 4] if with_roll else None)

    def roll_at(self, t: float) -> float:
        """The roll about the shaft at ``t`` relative to the first sample's [rad] (0 for a path without roll)."""
        if self.rolls is None:
            return 0.0
        return float(_spline_value(self.times, self.rolls[:, None], self._roll_second, t)[0])

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        times, points, second = self.times, self.points, self._second
        if t <= times[0]:
            return points[0].copy(), np.zeros(3), np.zeros(3)
        if t >= times[-1]:
            return points[-1].copy(), np.zeros(3), np.zeros(3)
        i = int(np.searchsorted(times, t, side="right")) - 1
        h = times[i + 1] - times[i]
        a = (times[i + 1] - t) / h
        b = 1.0 - a
        y0, y1, m0, m1 = points[i], points[i + 1], second[i], second[i + 1]
        p = a * y0 + b * y1 + ((a**3 - a) * m0 + (b**3 - b) * m1) * h**2 / 6.0
        v = (y1 - y0) / h + (-(3.0 * a**2 - 1.0) * m0 + (3.0 * b**2 - 1.0) * m1) * h / 6.0
        acc = a * m0 + b * m1
        return p, v, acc

    def describe(self) -> dict:
        return {"kind": "path", "source": self.source, "samples": len(self.times), "duration_s": self.duration}
