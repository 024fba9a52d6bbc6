"""The endoscope's camera: where it looks from the tip, what it sees, and where a point lands in the picture.

Camera axes follow the OpenCV convention that viser's cameras use: x to the image's
right, y down the image, z along the view direction. For 0 deg optics the camera is
the tip frame itself (z out of the scope); a 30 deg scope looks 30 deg off the shaft,
so its camera is the tip frame turned about its x axis by the optics angle. Rolling
the scope about its shaft turns the picture and, with angled optics, sweeps the view
around the shaft: that is how a 30 deg scope looks around.

Clipping: the near plane (4 mm) sits inside the virtual fixture's 5 mm margin, so tissue
the tip is allowed to approach is never cut away; the far plane (250 mm) lies beyond the
deepest point of the insufflated cavity. Working distances are 20-150 mm.
"""

from dataclasses import dataclass

import numpy as np

from telemanip.errors import ConfigurationError

#: Near and far clipping distances of the endoscope camera [m].
NEAR_CLIP = 0.004
FAR_CLIP = 0.25


def _rotation_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


@dataclass(frozen=True)
class EndoscopeCamera:
    """The optics at the scope's tip.

    Attributes:
        optics_angle_deg: angle of the view from the shaft axis [deg] (0 or 30 in practice).
        field_of_view_deg: vertical field of view [deg].
        aspect: image width over height.
        near: near clipping distance [m].
        far: far clipping distance [m].
    """

    optics_angle_deg: float = 0.0
    field_of_view_deg: float = 70.0
    aspect: float = 16.0 / 9.0
    near: float = NEAR_CLIP
    far: float = FAR_CLIP

    def __post_init__(self) -> None:
        if not (np.isfinite(self.optics_angle_deg) and 0.0 <= self.optics_angle_deg <= 70.0):
            raise ConfigurationError(f"optics angle {self.optics_angle_deg!r} deg must lie in [0, 70]")
        if not (np.isfinite(self.field_of_view_deg) and 10.0 <= self.field_of_view_deg <= 120.0):
            raise ConfigurationError(f"field of view {self.field_of_view_deg!r} deg must lie in [10, 120]")
        if not (0.0 < self.near < self.far):
            raise ConfigurationError(f"clipping distances {self.near!r}, {self.far!r} m need 0 < near < far")

    @classmethod
    def of(cls, endoscope, optics_angle_deg: float | None = None) -> "EndoscopeCamera":
        """The camera of an :class:`~telemanip.model.endoscope.Endoscope` (its FOV and optics)."""
        angle = endoscope.optics_angle_deg if optics_angle_deg is None else optics_angle_deg
        return cls(optics_angle_deg=angle, field_of_view_deg=endoscope.field_of_view_deg)

    def pose(self, tip_pose: np.ndarray) -> np.ndarray:
        """4x4 camera pose (OpenCV axes) for a 4x4 tip pose, in the tip pose's frame."""
        pose = np.array(tip_pose, float, copy=True)
        pose[:3, :3] = pose[:3, :3] @ _rotation_x(np.radians(self.optics_angle_deg))
        return pose

    def image_coordinates(self, camera_pose: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where points land in the picture.

        Args:
            camera_pose: 4x4 camera pose (from :meth:`pose`).
            points: (n, 3) or (3,) points in the same frame [m].

        Returns:
            ((n, 2) image coordinates as fractions of the half height, x right and y *up*,
            so the image centre is (0, 0) and the top edge y = 1; (n,) depth along the
            view direction [m], negative behind the camera).
        """
        points = np.atleast_2d(np.asarray(points, float))
        local = (points - camera_pose[:3, 3]) @ camera_pose[:3, :3]
        depth = local[:, 2]
        scale = np.tan(0.5 * np.radians(self.field_of_view_deg))
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = np.column_stack([local[:, 0], -local[:, 1]]) / (depth[:, None] * scale)
        return xy, depth

    def picture_centre(self, camera_pose: np.ndarray, distance: float) -> np.ndarray:
        """The point ``distance`` [m] ahead along the view axis (what the image centre shows at that range)."""
        return camera_pose[:3, 3] + distance * camera_pose[:3, 2]
