"""Aim the scope at a point of the picture: which tissue a click shows, and where the tip must go to centre it.

A click in the endoscope picture is a ray from the camera. :func:`pick_tissue` follows it
to the first tissue it meets (sphere tracing on the patient's signed-distance grid, as the
task's targets are placed). :func:`aim_at` finds the tip position that brings that point
to the picture's centre at a viewing distance ``d``:

* the scope pivots about the trocar point (the origin), so the camera sits on the shaft
  line at ``s u`` (depth ``s``, shaft direction ``u``);
* the view leaves the camera along ``w``: ``u`` itself for 0 deg optics; for angled optics
  the current view direction carried to the new shaft by the smallest rotation, which is
  the live trocar solve's own rule for the roll (the scope does not spin as it moves,
  :mod:`telemanip.model.trocar`);
* centring means ``s u + d w(u) = X``; for 0 deg optics ``u = X / |X|`` and ``s = |X| - d``,
  for angled optics a fixed-point iteration on ``u`` that converges in a few steps.

Distances are tried from the middle of the task's 40-60 mm outwards, then the scope's wider
working range; the first that the master's depth and angle limits and the virtual fixture
allow wins. If none does, the aim is refused with the limit that stopped the nearest one.
"""

from dataclasses import dataclass

import numpy as np

from telemanip.engine.master import MasterLimits
from telemanip.model.distance_grid import DistanceGrid

#: Viewing distances tried, in order [m]: the task's 40-60 mm from its middle out, then 20-150 mm.
PREFERRED_DISTANCES = tuple(0.001 * d for d in sorted(range(40, 61), key=lambda d: (abs(d - 50), d)))
FALLBACK_DISTANCES = tuple(0.001 * d for d in list(range(39, 19, -1)) + list(range(61, 151)))

#: Farthest a picked ray is followed [m] (the camera's far clip).
PICK_RANGE = 0.25


@dataclass(frozen=True)
class Aim:
    """The result of aiming at a point.

    Attributes:
        tip: the tip position that centres the point (trocar frame) [m], or None if refused.
        distance: the viewing distance it gives [m] (NaN if refused).
        refusal: why the point cannot be centred (naming the limit), or None.
        note: a remark on an accepted aim (a distance outside 40-60 mm and why), or None.
    """

    tip: np.ndarray | None
    distance: float
    refusal: str | None = None
    note: str | None = None


def pick_tissue(grid: DistanceGrid, origin: np.ndarray, direction: np.ndarray, anatomy=None) -> np.ndarray | None:
    """The first tissue point on a ray (trocar frame), or None if it meets none within :data:`PICK_RANGE`.

    Args:
        grid: the tissues' signed-distance grid (positive in free space).
        origin: the ray's start [m].
        direction: its direction (any length).
        anatomy: the tissues' meshes: a ray that leaves the grid's box (the cavity wall reaches
            beyond it) is cast on them instead.
    """
    origin = np.asarray(origin, float)
    u = np.asarray(direction, float)
    u = u / np.linalg.norm(u)
    s = 0.0
    while s < PICK_RANGE:
        p = origin + s * u
        if not grid.contains(p):
            return _cast_on_meshes(anatomy, origin, u) if anatomy is not None else None
        d = grid.sample(p)[0]
        if d < 2e-5:
            return p
        s += max(d, 2e-5)
    return None


def _cast_on_meshes(anatomy, origin: np.ndarray, u: np.ndarray) -> np.ndarray | None:
    """The nearest hit of the ray on the tissues' meshes within :data:`PICK_RANGE` (trimesh's ray test)."""
    best = None
    for tissue in anatomy.tissues:
        hits, _, _ = tissue.mesh.ray.intersects_location(origin[None], u[None], multiple_hits=False)
        for hit in hits:
            s = float((hit - origin) @ u)
            if 0.0 <= s <= PICK_RANGE and (best is None or s < best[0]):
                best = (s, hit)
    return None if best is None else np.asarray(best[1], float)


def _carried(w0: np.ndarray, u0: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``w0`` turned by the smallest rotation that takes ``u0`` to ``u`` (Rodrigues)."""
    axis = np.cross(u0, u)
    sine, cosine = float(np.linalg.norm(axis)), float(u0 @ u)
    if sine < 1e-12:
        return w0.copy()
    k = axis / sine
    return w0 * cosine + np.cross(k, w0) * sine + k * (k @ w0) * (1.0 - cosine)


def centring_tip(point: np.ndarray, distance: float, shaft: np.ndarray, view: np.ndarray) -> np.ndarray:
    """The tip position that puts ``point`` on the view axis at ``distance`` (trocar frame) [m].

    Args:
        point: the point to centre [m].
        distance: viewing distance [m].
        shaft: the scope's shaft direction now (unit, out of the scope).
        view: the camera's view direction now (unit; equal to ``shaft`` for 0 deg optics).
    """
    point = np.asarray(point, float)
    u0, w0 = np.asarray(shaft, float), np.asarray(view, float)
    u = point / np.linalg.norm(point)
    for _ in range(50):
        tip = point - distance * _carried(w0, u0, u)
        u_next = tip / np.linalg.norm(tip)
        if np.linalg.norm(u_next - u) < 1e-12:
            break
        u = u_next
    return point - distance * _carried(w0, u0, u)


def aim_at(
    point: np.ndarray,
    shaft: np.ndarray,
    view: np.ndarray,
    limits: MasterLimits,
    clearance=None,
    margin: float = 0.0,
) -> Aim:
    """Where the tip must go to centre ``point``, or why it cannot.

    Args:
        point: the point to centre (trocar frame) [m].
        shaft: the shaft direction now (unit).
        view: the view direction now (unit).
        limits: the master's insertion depth and angle limits.
        clearance: a function giving a tip position's distance to tissue [m] (the virtual
            fixture's), or None when the fixture is off.
        margin: the fixture's margin [m]: a tip closer to tissue is refused.
    """
    first_refusal = None
    for distance in PREFERRED_DISTANCES + FALLBACK_DISTANCES:
        if distance >= float(np.linalg.norm(point)) - 1e-3:
            refusal = f"the point is only {1e3 * np.linalg.norm(point):.0f} mm from the trocar"
        else:
            refusal = _limit_broken(centring_tip(point, distance, shaft, view), limits, clearance, margin)
        if refusal is None:
            tip = centring_tip(point, distance, shaft, view)
            note = None
            if not 0.04 - 1e-9 <= distance <= 0.06 + 1e-9:
                note = f"centred at {1e3 * distance:.0f} mm, outside the task's 40-60 mm: {first_refusal}"
            return Aim(tip, distance, None, note)
        if first_refusal is None:
            first_refusal = refusal
    return Aim(None, float("nan"), f"the scope cannot centre this point: {first_refusal}")


def _limit_broken(tip: np.ndarray, limits: MasterLimits, clearance, margin: float) -> str | None:
    depth = float(np.linalg.norm(tip))
    angle = float(np.degrees(np.arccos(np.clip(tip[2] / depth, -1.0, 1.0))))
    if angle > limits.max_angle_deg:
        return f"the shaft would lean {angle:.0f} deg from the trocar axis (angle limit {limits.max_angle_deg:g} deg)"
    if depth < limits.min_depth:
        return f"the tip would sit {1e3 * depth:.0f} mm deep (insertion limit {1e3 * limits.min_depth:.0f} mm)"
    if depth > limits.max_depth:
        return f"the tip would sit {1e3 * depth:.0f} mm deep (insertion limit {1e3 * limits.max_depth:.0f} mm)"
    if clearance is not None and clearance(tip) < margin:
        return f"the tip would come within {1e3 * margin:g} mm of tissue (virtual fixture)"
    return None
