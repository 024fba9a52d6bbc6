"""The camera-navigation task's numbered targets: where rays from the trocar first meet tissue.

The targets belong to the patient (the app draws them, the fixture keeps the scope off the tissue
they sit on); what counts as reaching one is the task's (:mod:`telemanip.tasks.camera_navigation`).
"""

from dataclasses import dataclass

import numpy as np

from telemanip.errors import ConfigurationError
from telemanip.model.anatomy import Anatomy
from telemanip.model.distance_grid import DistanceGrid

#: Directions of the default targets from the trocar: (angle from the trocar axis [deg],
#: azimuth about it [deg], 0 = towards the head). Each target is where that ray meets tissue.
# target 1 lies off the trocar axis, so the home pose (looking down the axis) does not already centre it
DEFAULT_TARGET_RAYS = ((8.0, 0.0), (10.0, 60.0), (20.0, 300.0), (16.0, 240.0), (20.0, 120.0))


@dataclass(frozen=True)
class TaskTarget:
    """A numbered target on a tissue surface.

    Attributes:
        number: 1, 2, ... (the order to visit).
        tissue: name of the tissue it sits on.
        position: trocar frame [m].
    """

    number: int
    tissue: str
    position: np.ndarray


def place_targets(
    anatomy: Anatomy, grid: DistanceGrid, rays: tuple[tuple[float, float], ...] = DEFAULT_TARGET_RAYS
) -> list[TaskTarget]:
    """Targets where rays from the trocar first meet tissue (sphere tracing on the distance grid).

    Args:
        anatomy: the tissues (to name the one hit).
        grid: their signed-distance grid.
        rays: (angle from the axis [deg], azimuth [deg]) per target.

    Raises:
        ConfigurationError: a ray meets no tissue inside the grid.
    """
    targets = []
    for number, (angle, azimuth) in enumerate(rays, start=1):
        a, b = np.radians(angle), np.radians(azimuth)
        u = np.array([np.sin(a) * np.cos(b), np.sin(a) * np.sin(b), np.cos(a)])
        s = 0.045  # the shallowest insertion: inside the gas space
        while True:
            p = s * u
            if not grid.contains(p):
                raise ConfigurationError(
                    f"target ray {number} ({angle} deg, {azimuth} deg) meets no tissue in the grid"
                )
            d = grid.sample(p)[0]
            if d < 2e-5:
                break
            s += max(d, 2e-5)
        inside = anatomy.tissues[int(np.argmax([t.is_tissue(p + 0.001 * u)[0] for t in anatomy.tissues]))]
        targets.append(TaskTarget(number, inside.name, p))
    return targets
