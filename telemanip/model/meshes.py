"""Link and endoscope geometry, generated with trimesh (no third-party meshes).

Every mesh is built in the standard-DH frame of its link (frame 0 for the base),
from capsules, cylinders and boxes sized after the real PUMA 560. The shapes are
for display only; the dynamics come from the published inertial parameters.
"""

import numpy as np
import trimesh

from telemanip.model import puma560_parameters as P

#: Facets around a cylinder: enough to look round, few enough to stream fast.
_SECTIONS = 32


def _segment_cylinder(radius: float, start: tuple, end: tuple) -> trimesh.Trimesh:
    """Solid cylinder between two points [m]."""
    return trimesh.creation.cylinder(radius=radius, segment=np.array([start, end], float), sections=_SECTIONS)


def _segment_capsule(radius: float, start: tuple, end: tuple) -> trimesh.Trimesh:
    """Capsule whose cap centres sit at two points [m]."""
    start_point = np.asarray(start, float)
    end_point = np.asarray(end, float)
    axis = end_point - start_point
    length = float(np.linalg.norm(axis))
    capsule = trimesh.creation.capsule(height=length, radius=radius, count=[_SECTIONS, _SECTIONS])
    # trimesh's capsule runs along +z from 0 to height; rotate +z onto the axis.
    transform = trimesh.geometry.align_vectors([0.0, 0.0, 1.0], axis / length)
    transform[:3, 3] = start_point
    capsule.apply_transform(transform)
    return capsule


def _box(extents: tuple, centre: tuple) -> trimesh.Trimesh:
    transform = np.eye(4)
    transform[:3, 3] = centre
    return trimesh.creation.box(extents=extents, transform=transform)


def _merge(parts: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    return trimesh.util.concatenate(parts)


def link_meshes() -> dict[str, trimesh.Trimesh]:
    """Meshes of the bare arm, keyed ``base`` and ``link1`` .. ``link6``, each in its DH frame."""
    d, a = P.DH_D, P.DH_A
    shoulder_height = d[0]
    upper_arm_z = 0.21  # upper arm runs outboard of the shoulder, along +z2
    meshes = {
        "base": _merge(
            [
                _segment_cylinder(0.16, (0, 0, 0), (0, 0, 0.03)),
                _segment_cylinder(0.09, (0, 0, 0.03), (0, 0, shoulder_height - 0.18)),
            ]
        ),
        # Frame 1: origin at the shoulder, y1 up along joint 1, z1 along joint 2.
        "link1": _merge(
            [
                _segment_cylinder(0.085, (0, -0.18, 0), (0, -0.02, 0)),
                _segment_cylinder(0.095, (0, 0, -0.06), (0, 0, 0.15)),
            ]
        ),
        # Frame 2: origin on the elbow axis (z2); the shoulder is at x = -a2.
        "link2": _merge(
            [
                _segment_cylinder(0.09, (-a[1], 0, 0.15), (-a[1], 0, 0.27)),
                _segment_capsule(0.065, (-a[1], 0, upper_arm_z), (0, 0, upper_arm_z)),
                _segment_cylinder(0.07, (0, 0, 0.15), (0, 0, 0.27)),
                _box((0.16, 0.12, 0.06), (-a[1] - 0.05, 0, upper_arm_z)),
            ]
        ),
        # Frame 3: z3 along the forearm; the elbow axis is along y3 through x = -a3.
        "link3": _merge(
            [
                _segment_cylinder(0.07, (-a[2], -0.12, 0), (-a[2], 0.05, 0)),
                _segment_capsule(0.05, (0, 0, 0), (0, 0, d[3] - 0.10)),
            ]
        ),
        # Frame 4: at the wrist centre; y4 along the forearm, z4 along joint 5.
        "link4": _merge(
            [
                _segment_cylinder(0.045, (0, -0.11, 0), (0, -0.035, 0)),
                _segment_cylinder(0.03, (0, 0, -0.045), (0, 0, 0.045)),
            ]
        ),
        # Frame 5: z5 along joint 6, the tool axis.
        "link5": _merge(
            [
                trimesh.creation.icosphere(subdivisions=2, radius=0.032),
                _segment_cylinder(0.024, (0, 0, 0), (0, 0, 0.036)),
            ]
        ),
        # Frame 6: the flange at the end of the tool axis.
        "link6": _segment_cylinder(0.03, (0, 0, 0.036), (0, 0, P.FLANGE_OFFSET)),
    }
    return meshes
