"""The inside of the patient: an insufflated abdominal cavity with its organs, generated procedurally.

Everything is built with numpy and trimesh from a seed (no downloaded models), in the
trocar frame (origin at the incision, z into the patient, x towards the head, y
towards the patient's right) [m]. The layout follows a supine patient with the port
at the umbilicus and the abdomen inflated to about 12-15 mmHg:

* the **inner abdominal wall** (peritoneum), a closed dome-like surface 20 mm under
  the skin at the port and 190 mm deep at the back; the gas-filled cavity is inside it;
* the **liver** under the diaphragm, cranial and to the right, a flattened wedge;
* the **gallbladder** under the liver's free edge;
* the **stomach**, cranial and to the left, a bent bean;
* **bowel loops**: closed tubes of 26-32 mm diameter heaped on the floor of the cavity.

Each solid organ is a *star-shaped* surface: a unit sphere whose radius is modulated by
smooth random bumps (von Mises lobes on the sphere), scaled by semi-axes, bent and
rotated. Its mesh is an icosphere pushed onto that surface, so it is closed
(watertight) and free of self-intersections by construction, and the inside test is
exact in closed form. A bowel loop is a closed tube around a smooth closed centreline;
its mesh has no caps to leak through and its inside test is the distance to that line.
The colours are tissue colours with a seeded mottling per vertex.

These closed surfaces are what the forbidden-region fixture (:mod:`telemanip.engine.fixture`)
keeps the tip away from; :mod:`telemanip.model.distance_grid` turns them into a
signed-distance grid.
"""

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from telemanip.errors import ConfigurationError

#: Subdivisions of the icosphere behind every solid surface (4: 2562 vertices, 5120 faces).
SPHERE_SUBDIVISIONS = 4

#: Tissue colours, RGB 0-255 (typical laparoscopic appearance under a white xenon/LED light).
COLORS = {
    "abdominal_wall": (196, 112, 104),
    "liver": (122, 40, 34),
    "gallbladder": (92, 128, 62),
    "stomach": (206, 142, 128),
    "bowel": (214, 150, 124),
}


@dataclass(frozen=True, eq=False)
class Tissue:
    """One closed tissue surface.

    Attributes:
        name: ``abdominal_wall``, ``liver``, ``gallbladder``, ``stomach`` or ``bowel_N``.
        mesh: closed triangle mesh in the trocar frame [m], with per-vertex colours.
        color: base RGB colour 0-255.
        cavity: True for the abdominal wall, whose *inside* is the free (gas) space;
            False for an organ, whose inside is tissue.
        contains: exact inside test of the generating surface, ``(n, 3) points [m] -> (n,) bool``.
    """

    name: str
    mesh: trimesh.Trimesh
    color: tuple[int, int, int]
    cavity: bool
    contains: Callable[[np.ndarray], np.ndarray]

    def is_tissue(self, points: np.ndarray) -> np.ndarray:
        """(n,) bool: the points lie in this tissue (outside the cavity, or inside an organ)."""
        inside = self.contains(np.asarray(points, float).reshape(-1, 3))
        return ~inside if self.cavity else inside


@dataclass(frozen=True, eq=False)
class Anatomy:
    """The abdominal cavity and its organs, in the trocar frame.

    Attributes:
        seed: the seed the shapes and colours were drawn from.
        tissues: the closed surfaces, the abdominal wall first.
    """

    seed: int
    tissues: tuple[Tissue, ...]

    def tissue(self, name: str) -> Tissue:
        """The tissue called ``name``."""
        for tissue in self.tissues:
            if tissue.name == name:
                return tissue
        raise ConfigurationError(f"no tissue {name!r}; known: {', '.join(t.name for t in self.tissues)}")

    def in_tissue(self, points: np.ndarray) -> np.ndarray:
        """(n,) bool: inside any organ or beyond the abdominal wall (not in the gas-filled space)."""
        points = np.asarray(points, float).reshape(-1, 3)
        result = np.zeros(len(points), bool)
        for tissue in self.tissues:
            result |= tissue.is_tissue(points)
        return result

    def boundary_triangles(self) -> np.ndarray:
        """(n, 3, 3) triangles on the boundary of the free space [m].

        A triangle whose centroid lies inside another organ, or an organ's triangle beyond
        the abdominal wall, is hidden inside tissue and left out, so distances measured to
        these triangles are the distance to the free space's boundary from both sides
        (accurate to about a triangle's size along the seams where surfaces cross).
        """
        kept = []
        for tissue in self.tissues:
            triangles = np.asarray(tissue.mesh.triangles)
            centroids = triangles.mean(axis=1)
            hidden = np.zeros(len(triangles), bool)
            for other in self.tissues:
                if other is not tissue:
                    hidden |= other.is_tissue(centroids)
            kept.append(triangles[~hidden])
        return np.concatenate(kept)

    def combined_mesh(self) -> trimesh.Trimesh:
        """All surfaces in one mesh (for distance queries and ray casts) [m]."""
        return trimesh.util.concatenate([t.mesh for t in self.tissues])

    def in_world(self, trocar_pose: np.ndarray) -> list[tuple[str, trimesh.Trimesh, tuple[int, int, int]]]:
        """(name, mesh in the world frame, colour) of every tissue, for a scene; ``trocar_pose`` is 4x4."""
        parts = []
        for tissue in self.tissues:
            mesh = tissue.mesh.copy()
            mesh.apply_transform(trocar_pose)
            parts.append((tissue.name, mesh, tissue.color))
        return parts


# ---- star-shaped surfaces ------------------------------------------------------------------


@lru_cache(maxsize=4)
def _unit_sphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    return np.asarray(sphere.vertices, float), np.asarray(sphere.faces, np.int64)


@dataclass(frozen=True)
class StarShape:
    """A closed surface ``c + R B(a * rho(u) u)`` over unit directions ``u``.

    Attributes:
        centre: (3,) centre [m].
        rotation: (3, 3) body-to-trocar rotation.
        semi_axes: (3,) semi-axes before the radial modulation [m].
        lobe_directions: (k, 3) unit directions of the smooth bumps.
        lobe_amplitudes: (k,) relative heights of the bumps (negative: dents).
        lobe_sharpness: (k,) von Mises concentrations (larger: narrower bumps).
        bend: bend of the body x axis towards body z, curvature [1/m] (0: straight).
    """

    centre: np.ndarray
    rotation: np.ndarray
    semi_axes: np.ndarray
    lobe_directions: np.ndarray
    lobe_amplitudes: np.ndarray
    lobe_sharpness: np.ndarray
    bend: float = 0.0

    def radius(self, u: np.ndarray) -> np.ndarray:
        """Relative radius rho(u) > 0 for (n, 3) unit directions."""
        lobes = np.exp(self.lobe_sharpness * (u @ self.lobe_directions.T - 1.0))
        return 1.0 + lobes @ self.lobe_amplitudes

    def _bend(self, body: np.ndarray, sign: float) -> np.ndarray:
        """Bend (sign +1) or unbend (-1) body coordinates: z shifted by bend * x^2 / 2."""
        if self.bend == 0.0:
            return body
        out = body.copy()
        out[:, 2] += sign * 0.5 * self.bend * body[:, 0] ** 2
        return out

    def surface(self, directions: np.ndarray) -> np.ndarray:
        """Surface points [m] for (n, 3) unit directions."""
        body = self.semi_axes * (self.radius(directions)[:, None] * directions)
        return self._bend(body, 1.0) @ self.rotation.T + self.centre

    def contains(self, points: np.ndarray) -> np.ndarray:
        """(n,) bool: inside the surface (exact for the surface, not for its tessellation)."""
        body = self._bend((np.asarray(points, float).reshape(-1, 3) - self.centre) @ self.rotation, -1.0)
        scaled = body / self.semi_axes
        norm = np.linalg.norm(scaled, axis=1)
        u = scaled / np.maximum(norm, 1e-12)[:, None]
        return norm < self.radius(u)

    def mesh(self, subdivisions: int = SPHERE_SUBDIVISIONS) -> trimesh.Trimesh:
        """The icosphere pushed onto the surface: closed, with the sphere's outward orientation."""
        vertices, faces = _unit_sphere(subdivisions)
        return trimesh.Trimesh(self.surface(vertices), faces.copy(), process=False)


def _rotation(yaw: float, pitch: float = 0.0, roll: float = 0.0) -> np.ndarray:
    """Rz(yaw) Ry(pitch) Rx(roll) [rad]."""
    cz, sz, cy, sy, cx, sx = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]])
    return rz @ ry @ rx


def _random_lobes(rng: np.random.Generator, count: int, amplitude: float, sharpness: tuple[float, float]):
    directions = rng.normal(size=(count, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    amplitudes = rng.uniform(-amplitude, amplitude, count)
    return directions, amplitudes, rng.uniform(*sharpness, count)


def _star(
    rng: np.random.Generator,
    centre_mm: tuple[float, float, float],
    semi_axes_mm: tuple[float, float, float],
    rotation: np.ndarray,
    variation: float,
    shaping: list[tuple[tuple[float, float, float], float, float]] = (),
    bend_per_m: float = 0.0,
) -> StarShape:
    """A star shape with random surface variation plus fixed shaping lobes ((direction, amplitude, sharpness))."""
    directions, amplitudes, sharpness = _random_lobes(rng, 24, variation, (4.0, 14.0))
    if shaping:
        fixed = np.array([s[0] for s in shaping], float)
        fixed /= np.linalg.norm(fixed, axis=1, keepdims=True)
        directions = np.vstack([directions, fixed])
        amplitudes = np.concatenate([amplitudes, [s[1] for s in shaping]])
        sharpness = np.concatenate([sharpness, [s[2] for s in shaping]])
    return StarShape(
        centre=np.array(centre_mm) * 1e-3,
        rotation=rotation,
        semi_axes=np.array(semi_axes_mm) * 1e-3,
        lobe_directions=directions,
        lobe_amplitudes=amplitudes,
        lobe_sharpness=sharpness,
        bend=bend_per_m,
    )


# ---- bowel loops ---------------------------------------------------------------------------


@dataclass(frozen=True)
class TubeLoop:
    """A closed tube of constant radius around a closed centreline.

    Attributes:
        centreline: (n, 3) closed polyline (the last point joins the first) [m].
        radius: tube radius [m].
    """

    centreline: np.ndarray
    radius: float

    def distance_to_centreline(self, points: np.ndarray, neighbours: int = 4) -> np.ndarray:
        """(m,) distance of each point to the closed polyline [m].

        The segments examined are those at the ``neighbours`` nearest vertices: exact
        wherever the nearest point of the line is within a few vertex spacings of the
        nearest vertex, i.e. everywhere closer than the tube's radius for a line sampled
        much finer than that radius (as built: 1-2 mm against 13-15 mm).
        """
        points = np.asarray(points, float).reshape(-1, 3)
        a = self.centreline
        n = len(a)
        _, nearest = cKDTree(a).query(points, k=neighbours)
        best = np.full(len(points), np.inf)
        for segment_start in (nearest, (nearest - 1) % n):
            start = a[segment_start]
            delta = a[(segment_start + 1) % n] - start
            offset = points[:, None, :] - start
            s = np.clip(np.einsum("mkj,mkj->mk", offset, delta) / np.einsum("mkj,mkj->mk", delta, delta), 0.0, 1.0)
            residual = offset - s[..., None] * delta
            best = np.minimum(best, np.sqrt(np.einsum("mkj,mkj->mk", residual, residual)).min(axis=1))
        return best

    def contains(self, points: np.ndarray) -> np.ndarray:
        """(m,) bool: inside the tube."""
        points = np.asarray(points, float).reshape(-1, 3)
        near = np.all(points > self.centreline.min(axis=0) - self.radius, axis=1) & np.all(
            points < self.centreline.max(axis=0) + self.radius, axis=1
        )
        inside = np.zeros(len(points), bool)
        inside[near] = self.distance_to_centreline(points[near]) < self.radius
        return inside

    def mesh(self, sections: int = 24) -> trimesh.Trimesh:
        """Rings around the centreline, joined end to start: closed, outward faces."""
        c = self.centreline
        n = len(c)
        tangent = np.roll(c, -1, axis=0) - np.roll(c, 1, axis=0)
        tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
        # the loops lie roughly across the trocar axis, so that axis is never along the tangent
        normal = np.cross(tangent, [0.0, 0.0, 1.0])
        normal /= np.linalg.norm(normal, axis=1, keepdims=True)
        binormal = np.cross(tangent, normal)
        angles = 2.0 * np.pi * np.arange(sections) / sections
        ring = np.cos(angles)[None, :, None] * normal[:, None, :] + np.sin(angles)[None, :, None] * binormal[:, None, :]
        vertices = (c[:, None, :] + self.radius * ring).reshape(-1, 3)
        i = np.arange(n)[:, None]
        j = np.arange(sections)[None, :]
        a = i * sections + j
        b = ((i + 1) % n) * sections + j
        c_next = ((i + 1) % n) * sections + (j + 1) % sections
        d = i * sections + (j + 1) % sections
        faces = np.concatenate(
            [np.stack([a, b, c_next], -1).reshape(-1, 3), np.stack([a, c_next, d], -1).reshape(-1, 3)]
        )
        mesh = trimesh.Trimesh(vertices, faces, process=False)
        if mesh.volume < 0.0:  # the ring's winding decides the orientation: make it outward
            mesh.invert()
        return mesh


def _loop_is_simple(line: np.ndarray, radius: float) -> bool:
    """The tube of ``radius`` around the closed ``line`` neither folds nor touches itself.

    Folding: the centreline's radius of curvature must exceed 1.2 radii. Touching: points
    farther apart along the line than half a turn of the tube must be more than 2.05 radii apart.
    """
    forward, backward = np.roll(line, -1, axis=0), np.roll(line, 1, axis=0)
    a, b = forward - line, line - backward
    turn = np.linalg.norm(np.cross(a, b), axis=1) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    curvature = 2.0 * turn / np.linalg.norm(forward - backward, axis=1)  # sin of the turn over the mean spacing
    if curvature.max() * 1.2 * radius >= 1.0:
        return False
    step = np.linalg.norm(a, axis=1).mean()
    n = len(line)
    gap = np.abs(np.arange(n)[:, None] - np.arange(n)[None])
    along = np.minimum(gap, n - gap) * step
    apart = np.linalg.norm(line[:, None] - line[None], axis=2)
    return bool(apart[along > np.pi * radius].min() > 2.05 * radius)


def _bowel_loop(rng: np.random.Generator, centre_mm, size_mm, radius_mm: float, points: int = 160) -> TubeLoop:
    """A wavy closed loop: an ellipse with random harmonics in the plane and a gentle up-down.

    Draws that would fold or touch the tube are drawn again (the draws still follow the seed).
    """
    s = 2.0 * np.pi * np.arange(points) / points
    for _ in range(50):
        x = size_mm[0] * np.cos(s)
        y = size_mm[1] * np.sin(s)
        z = np.zeros_like(s)
        for k in (2, 3):
            x += rng.uniform(-0.09, 0.09) * size_mm[0] * np.cos(k * s + rng.uniform(0, 2 * np.pi))
            y += rng.uniform(-0.09, 0.09) * size_mm[1] * np.sin(k * s + rng.uniform(0, 2 * np.pi))
            z += rng.uniform(-2.5, 2.5) * np.sin(k * s + rng.uniform(0, 2 * np.pi))
        yaw = rng.uniform(0.0, np.pi)
        planar = np.column_stack([x, y]) @ np.array([[np.cos(yaw), np.sin(yaw)], [-np.sin(yaw), np.cos(yaw)]])
        line = np.column_stack([planar, z]) + np.array(centre_mm)
        if _loop_is_simple(line, radius_mm):
            return TubeLoop(centreline=line * 1e-3, radius=radius_mm * 1e-3)
    raise ConfigurationError(f"no simple bowel loop of size {size_mm} mm and radius {radius_mm} mm in 50 draws")


# ---- colours -------------------------------------------------------------------------------


def _mottled(mesh: trimesh.Trimesh, color: tuple[int, int, int], rng: np.random.Generator, depth: float) -> None:
    """Per-vertex colours: the base colour darkened and lightened by smooth seeded noise (vessels, fat, shade)."""
    v = np.asarray(mesh.vertices)
    scale = rng.uniform(60.0, 140.0, (6, 3))  # spatial frequencies [1/m]
    phase = rng.uniform(0.0, 2.0 * np.pi, 6)
    noise = np.sin(np.einsum("nk,mk->nm", v, scale) + phase).mean(axis=1)
    factor = 1.0 + depth * noise / max(float(np.abs(noise).max()), 1e-9)
    rgb = np.clip(np.array(color, float)[None] * factor[:, None], 0, 255).astype(np.uint8)
    mesh.visual.vertex_colors = np.column_stack([rgb, np.full(len(rgb), 255, np.uint8)])


# ---- the whole abdomen ---------------------------------------------------------------------


def build_anatomy(seed: int = 0) -> Anatomy:
    """The insufflated abdomen of the default scene, drawn from ``seed``.

    The same seed gives the same meshes, vertex for vertex. Placement (trocar frame, mm):
    the cavity spans x -160..180, y -120..120 and z 20..190; liver centred at
    (78, 28, 98), gallbladder (40, 40, 132), stomach (60, -50, 120), four bowel loops on
    the floor at z 150-172.

    Args:
        seed: seed of the surface variation, bowel loop shapes and colours.

    Returns:
        The anatomy (built in about 0.1 s; ``python -m telemanip.studies.anatomy_bench`` times it).
    """
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigurationError(f"anatomy seed {seed!r} must be a non-negative integer")
    rng = np.random.default_rng(int(seed))
    tissues: list[Tissue] = []

    wall = _star(rng, (10.0, 0.0, 105.0), (170.0, 120.0, 85.0), np.eye(3), 0.025)
    wall_mesh = wall.mesh(SPHERE_SUBDIVISIONS + 1)
    wall_mesh.invert()  # seen and measured from the inside: faces point into the cavity
    tissues.append(Tissue("abdominal_wall", wall_mesh, COLORS["abdominal_wall"], True, wall.contains))

    liver = _star(
        rng,
        (78.0, 28.0, 98.0),
        (62.0, 80.0, 30.0),
        _rotation(np.radians(-15.0), np.radians(-12.0)),
        0.05,
        shaping=[((0.0, 1.0, 0.0), 0.35, 3.0), ((-1.0, 0.0, 0.4), -0.25, 5.0)],  # thick right lobe, thin free edge
    )
    tissues.append(Tissue("liver", liver.mesh(), COLORS["liver"], False, liver.contains))

    gallbladder = _star(
        rng,
        (40.0, 40.0, 132.0),
        (30.0, 13.0, 13.0),
        _rotation(np.radians(30.0), np.radians(25.0)),
        0.04,
        shaping=[((-1.0, 0.0, 0.0), 0.25, 4.0)],  # the fundus is wider than the neck
    )
    tissues.append(Tissue("gallbladder", gallbladder.mesh(3), COLORS["gallbladder"], False, gallbladder.contains))

    stomach = _star(
        rng,
        (60.0, -50.0, 120.0),
        (62.0, 34.0, 30.0),
        _rotation(np.radians(35.0), 0.0, np.radians(10.0)),
        0.05,
        shaping=[((1.0, 0.0, 0.0), 0.25, 3.0)],
        bend_per_m=9.0,
    )
    tissues.append(Tissue("stomach", stomach.mesh(), COLORS["stomach"], False, stomach.contains))

    loops = [
        ((-40.0, 10.0, 164.0), (55.0, 38.0), 15.0),
        ((-95.0, -45.0, 160.0), (45.0, 35.0), 14.0),
        ((-90.0, 55.0, 158.0), (42.0, 36.0), 14.5),
        ((10.0, -30.0, 170.0), (40.0, 30.0), 13.0),
    ]
    for index, (centre, size, radius) in enumerate(loops):
        loop = _bowel_loop(rng, centre, size, radius)
        tissues.append(Tissue(f"bowel_{index + 1}", loop.mesh(), COLORS["bowel"], False, loop.contains))

    for tissue in tissues:
        _mottled(tissue.mesh, tissue.color, rng, 0.35 if tissue.name == "liver" else 0.22)
    return Anatomy(seed=int(seed), tissues=tuple(tissues))
