"""The room as a picture-in-picture of the endoscope view: where the arm is, drawn in the scope picture's frame.

A live miniature, not a second render: the arm's links (their frames' origins joined, then the
scope to its tip), the instruments' shafts, the trocar point, the patient's outline on the table and the master handle,
seen from the room camera's side and projected orthographically onto a dark card in a corner of
the picture, the lower left unless that would hide a task target (:func:`choose_corner`: the
card covers 13 % of the round picture, and with target 2 centred it sat on the done target 1).
It is a client-scoped line
set under the page's scope-view frame (:mod:`telemanip_app.scope_overlay`), just in front of
the field stop, so the page draws it in
the very frame it draws the scope's picture in: it updates as often as the picture does, and
costs one small line set per moved state. (The picture's rate in software WebGL is what
:mod:`telemanip_app.picture_resolution` raises.)

Why not ``client.get_render`` (the page renders a given camera off screen): measured in this
app with one software-rendered page at 1280 x 800 on 2 shared cores, one 320 x 180 capture took
2.5-6.9 s (it waits for the page's next frames, each 0.4-1.4 s with the anatomy drawn), far from
the 5 frames/s asked; and each capture is a whole extra frame for that page.
"""

import numpy as np
import viser

from telemanip.model import Trocar

#: Depth of the card in front of the camera [m]: beyond the 4 mm near clip, in front of the field stop.
CARD_DEPTH = 0.00415

#: The card's half height and its centre, in units of the picture's half height at that depth.
CARD_HALF_HEIGHT = 0.27
CARD_CENTRE = (-0.42, 0.64)

#: Card aspect (width over height).
CARD_ASPECT = 1.6

#: The corners the card may sit in, by preference: its centre there, in half heights (x right, y down).
CORNERS = {
    "lower left": CARD_CENTRE,
    "lower right": (-CARD_CENTRE[0], CARD_CENTRE[1]),
    "upper left": (CARD_CENTRE[0], -CARD_CENTRE[1]),
    "upper right": (-CARD_CENTRE[0], -CARD_CENTRE[1]),
}

#: Half the room span the card shows [m] (the arm's reach and the table around the trocar).
ROOM_HALF_SPAN = 0.75

#: Colours: card, arm, scope, patient, handle (RGB 0-255).
CARD_COLOR, ARM_COLOR, SCOPE_COLOR = (40, 44, 52), (225, 225, 230), (60, 190, 90)
PATIENT_COLOR, HANDLE_COLOR = (226, 180, 160), (255, 120, 0)
#: The instruments' shafts (their steel).
INSTRUMENT_COLOR = (170, 175, 185)


def card_covers(corner: str, points: np.ndarray, margins: np.ndarray | float = 0.0) -> np.ndarray:
    """Which picture points the card in ``corner`` covers.

    Args:
        corner: a key of :data:`CORNERS`.
        points: (n, 2) picture points, in half heights from the centre (x right, y down).
        margins: how far around each point must stay clear too (a target's drawn radius) [half heights].

    Returns:
        (n,) bool.
    """
    cx, cy = CORNERS[corner]
    half_w, half_h = CARD_ASPECT * CARD_HALF_HEIGHT, CARD_HALF_HEIGHT
    points = np.atleast_2d(np.asarray(points, float)).reshape(-1, 2)
    margins = np.broadcast_to(np.asarray(margins, float), (len(points),))
    return (np.abs(points[:, 0] - cx) < half_w + margins) & (np.abs(points[:, 1] - cy) < half_h + margins)


def choose_corner(points: np.ndarray, weights: np.ndarray, margins: np.ndarray | float, present: str) -> str:
    """The corner whose card hides the least of what the picture shows.

    Each covered point costs its weight (the app weighs the current target most, then the done ones,
    then the pending ones). The card stays where it is unless another corner costs less, so it does
    not hop between equals; among equals it takes the first of :data:`CORNERS`.

    Args:
        points: (n, 2) picture points in half heights (x right, y down).
        weights: (n,) their weights.
        margins: clearance around each point [half heights].
        present: the card's corner now.
    """
    weights = np.asarray(weights, float)
    costs = {corner: float(weights[card_covers(corner, points, margins)].sum()) for corner in CORNERS}
    best = min(costs.values())
    return present if costs[present] <= best else next(c for c in CORNERS if costs[c] == best)


def room_axes(trocar: Trocar) -> tuple[np.ndarray, np.ndarray]:
    """The miniature's view from the room camera's side: (centre [m], rotation with columns right, down, forward)."""
    centre = np.asarray(trocar.origin, float) + np.array([-0.25, 0.0, 0.05])
    forward = np.array([0.75, 0.9, -0.55])
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    return centre, np.column_stack([right, down, forward])


def project(points: np.ndarray, centre: np.ndarray, axes: np.ndarray, half_height: float) -> np.ndarray:
    """World points [m] onto the card, in camera-frame coordinates at :data:`CARD_DEPTH` [m].

    Args:
        points: (n, 3) world points.
        centre: the room point at the card's centre.
        axes: the view's rotation (right, down, forward).
        half_height: the picture's half height at the card's depth [m].
    """
    local = (np.asarray(points, float) - centre) @ axes
    scale = CARD_HALF_HEIGHT * half_height / ROOM_HALF_SPAN
    out = np.empty((len(local), 3))
    out[:, 0] = CARD_CENTRE[0] * half_height + scale * local[:, 0]
    out[:, 1] = CARD_CENTRE[1] * half_height + scale * local[:, 1]
    out[:, 2] = CARD_DEPTH - 1e-6  # the lines just in front of the card
    # nothing leaves the card
    half_w, half_h = CARD_ASPECT * CARD_HALF_HEIGHT * half_height, CARD_HALF_HEIGHT * half_height
    out[:, 0] = np.clip(out[:, 0], CARD_CENTRE[0] * half_height - half_w, CARD_CENTRE[0] * half_height + half_w)
    out[:, 1] = np.clip(out[:, 1], CARD_CENTRE[1] * half_height - half_h, CARD_CENTRE[1] * half_height + half_h)
    return out


class RoomMiniature:
    """The miniature of one page, under its scope-view frame.

    Args:
        scene: the page's own (client-scoped) scene.
        parent: the name of the frame that follows the scope's camera.
        trocar: the trocar (the patient's place).
        field_of_view_deg: the scope's vertical field of view [deg].
    """

    def __init__(self, scene: viser.SceneApi, parent: str, trocar: Trocar, field_of_view_deg: float) -> None:
        self.scene = scene
        self.name = f"{parent}/room_inset"
        self.half_height = CARD_DEPTH * np.tan(0.5 * np.radians(field_of_view_deg))
        # everything below is drawn for the lower left corner; this frame shifts it to another
        self.frame = scene.add_frame(self.name, show_axes=False)
        #: the corner the card is in (a key of CORNERS)
        self.corner = "lower left"
        self.centre, self.axes = room_axes(trocar)
        cx, cy = CARD_CENTRE[0] * self.half_height, CARD_CENTRE[1] * self.half_height
        hw, hh = CARD_ASPECT * CARD_HALF_HEIGHT * self.half_height, CARD_HALF_HEIGHT * self.half_height
        corners = np.array(
            [[cx + sx * hw, cy + sy * hh, CARD_DEPTH] for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
        )
        scene.add_mesh_simple(
            f"{self.name}/card", corners, np.array([[0, 1, 2], [0, 2, 3]], np.int32), color=CARD_COLOR, side="double"
        )
        # the patient's outline: the torso's footprint on the table around the trocar
        o = np.asarray(trocar.origin, float)
        angles = np.linspace(0.0, 2.0 * np.pi, 25)
        torso = np.column_stack(
            [o[0] + 0.12 + 0.38 * np.cos(angles), o[1] + 0.19 * np.sin(angles), np.full(25, o[2] - 0.1)]
        )
        outline = project(torso, self.centre, self.axes, self.half_height)
        scene.add_line_segments(
            f"{self.name}/patient",
            np.stack([outline[:-1], outline[1:]], axis=1),
            PATIENT_COLOR,
            thickness=1.5,
            thickness_units="screen",
        )
        self.trocar_mark = scene.add_icosphere(
            f"{self.name}/trocar",
            radius=0.03 * self.half_height,
            color=(240, 200, 60),
            position=tuple(project(o[None], self.centre, self.axes, self.half_height)[0]),
        )
        self.arm = None
        self.handle = None

    def place(self, corner: str) -> None:
        """Move the card (and all on it) to ``corner`` (a key of :data:`CORNERS`)."""
        if corner == self.corner:
            return
        cx, cy = CORNERS[corner]
        self.frame.position = ((cx - CARD_CENTRE[0]) * self.half_height, (cy - CARD_CENTRE[1]) * self.half_height, 0.0)
        self.corner = corner

    def update(
        self,
        link_origins: np.ndarray,
        tip: np.ndarray,
        handle: np.ndarray,
        instruments: list[tuple[np.ndarray, np.ndarray]] = (),
    ) -> None:
        """Redraw the arm (its links' origins, world [m], base first), the scope to ``tip``, the handle and
        each instrument's shaft (its far end and its tip, world [m])."""
        points = project(np.vstack([link_origins, tip[None]]), self.centre, self.axes, self.half_height)
        segments = np.stack([points[:-1], points[1:]], axis=1)
        colors = np.array([ARM_COLOR] * (len(segments) - 1) + [SCOPE_COLOR], np.uint8)
        if len(instruments):
            shafts = project(
                np.array([p for shaft in instruments for p in shaft]), self.centre, self.axes, self.half_height
            )
            segments = np.concatenate([segments, shafts.reshape(-1, 2, 3)])
            colors = np.concatenate([colors, np.array([INSTRUMENT_COLOR] * len(instruments), np.uint8)])
        colors = np.repeat(colors[:, None, :], 2, axis=1)
        if self.arm is None:
            self.arm = self.scene.add_line_segments(
                f"{self.name}/arm", segments, colors, thickness=3.0, thickness_units="screen"
            )
        else:
            self.arm.points = segments
        ball = project(np.asarray(handle, float)[None], self.centre, self.axes, self.half_height)[0]
        if self.handle is None:
            self.handle = self.scene.add_icosphere(
                f"{self.name}/handle", radius=0.04 * self.half_height, color=HANDLE_COLOR, position=tuple(ball)
            )
        else:
            self.handle.position = tuple(ball)
