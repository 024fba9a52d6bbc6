"""The scope view's task marks without a browser: the arrow's direction, and the inset's choice of corner."""

import numpy as np
import pytest

from telemanip_app.room_miniature import CORNERS, card_covers, choose_corner
from telemanip_app.scope_targets import IN_PICTURE, picture_points, pointer_angle

FOV = 70.0


def camera_at_origin():
    """A camera at the origin looking along +z (OpenCV axes: x right, y down the picture)."""
    return np.eye(4)


def ahead(x, y, depth=0.05):
    """A point at picture coordinates (x, y) [half heights] and ``depth`` [m]."""
    scale = np.tan(np.radians(0.5 * FOV))
    return np.array([x * depth * scale, y * depth * scale, depth])


def test_a_target_in_the_picture_needs_no_arrow_and_one_off_it_gets_one_that_points_its_way():
    pose = camera_at_origin()
    assert pointer_angle(pose, ahead(0.0, 0.0), FOV) is None
    assert pointer_angle(pose, ahead(0.6, -0.6), FOV) is None  # 0.85 of the half height: in the picture
    # just past the limit to the right, and far off to the lower left (y down: +pi/2 is down the picture)
    assert pointer_angle(pose, ahead(IN_PICTURE + 0.01, 0.0), FOV) == pytest.approx(0.0, abs=1e-12)
    assert pointer_angle(pose, ahead(-2.5, 2.9), FOV) == pytest.approx(np.arctan2(2.9, -2.5), abs=1e-12)
    # behind the camera: the way to turn is its side, not the mirrored picture point
    assert pointer_angle(pose, np.array([0.02, 0.0, -0.05]), FOV) == pytest.approx(0.0, abs=1e-12)
    # beyond the far clip (250 mm) the picture does not show it either
    assert pointer_angle(pose, ahead(0.0, -0.1, depth=0.3), FOV) == pytest.approx(-np.pi / 2, abs=1e-12)


def test_picture_points_says_which_targets_the_picture_shows():
    pose = camera_at_origin()
    seen = picture_points(pose, [ahead(0.2, 0.3), ahead(3.0, 0.0), [0.0, 0.0, -0.05], ahead(0.0, 0.0, 0.3)], FOV)
    np.testing.assert_allclose(seen.xy[0], [0.2, 0.3], atol=1e-12)
    assert list(seen.shown) == [True, False, False, False]
    # a 3 mm sphere at 50 mm is 0.086 of the half height across its radius, plus its number's 0.05
    assert seen.radius[0] == pytest.approx(0.003 / (0.05 * np.tan(np.radians(35.0))) + 0.05, rel=1e-12)


def test_the_inset_leaves_the_corner_where_a_target_is_and_stays_put_otherwise():
    # done target 1 as the picture shows it with target 2 centred (app, default patient): under the lower left card
    done_one = np.array([[-0.46, 0.41]])
    assert card_covers("lower left", done_one, 0.13)[0]
    assert choose_corner(done_one, [10.0], 0.13, "lower left") == "lower right"
    # nothing under the card where it is: it stays, even if another corner is as free
    assert choose_corner(np.array([[0.5, -0.5]]), [1.0], 0.1, "lower left") == "lower left"
    # the current target outweighs two done ones: the card covers the done ones rather than it
    points = np.array([[-0.45, 0.6], [0.45, 0.6], [0.4, -0.6], [-0.4, -0.6]])
    corner = choose_corner(points, [100.0, 10.0, 10.0, 10.0], 0.05, "lower left")
    assert corner != "lower left" and not card_covers(corner, points[:1], 0.05)[0]
    # wherever the current target is, some corner leaves it in sight (the cards above and below do
    # not meet; left and right ones share a strip 0.024 half heights wide at the middle)
    grid = np.stack(np.meshgrid(np.linspace(-1.2, 1.2, 49), np.linspace(-1.2, 1.2, 49)), -1).reshape(-1, 2)
    assert (sum(card_covers(c, grid, 0.13) for c in CORNERS).astype(int) < len(CORNERS)).all()
