"""The instruments' ports and limits: placement on the wall, the clamps against closed forms, the tip pose."""

import math

import numpy as np
import pytest

from telemanip.errors import ConfigurationError
from telemanip.model.anatomy import build_anatomy
from telemanip.model.instruments import (
    MAX_PORT_ANGLE_DEG,
    PIVOT_DEPTH_IN_WALL,
    PORT_AIM,
    WORKING_LENGTH,
    InstrumentPort,
    inner_wall_point,
    place_ports,
)


@pytest.fixture(scope="module")
def anatomy():
    return build_anatomy(0)


@pytest.fixture(scope="module")
def ports(anatomy):
    return place_ports(anatomy)


def test_each_pivot_sits_in_the_wall_as_deep_as_the_scopes(anatomy, ports):
    wall = anatomy.tissue("abdominal_wall")
    for port in ports:
        assert not wall.contains(port.pivot[None])[0]  # outside the gas space: in the wall
        # 20 mm along the cannula's way in, the inner surface is crossed (within the wall's slope)
        inside = port.pivot + (PIVOT_DEPTH_IN_WALL + 0.01) * port.axis
        assert wall.contains(inside[None])[0]
        assert np.linalg.norm(port.axis) == pytest.approx(1.0)
        aim = (PORT_AIM - port.pivot) / np.linalg.norm(PORT_AIM - port.pivot)
        assert port.axis @ aim == pytest.approx(1.0)
    # the scope's own port by the same rule: its inner wall is 20 mm under the trocar point
    assert inner_wall_point(anatomy, 0.0, 0.0)[2] == pytest.approx(0.02, abs=0.001)
    # the epigastric port is cranial to the midclavicular one, which is farther to the patient's right
    psm1, psm2 = ports
    assert psm1.pivot[0] > psm2.pivot[0] > 0.0 and psm2.pivot[1] > psm1.pivot[1] > 0.0


def test_a_skin_point_beyond_the_cavity_is_refused(anatomy):
    with pytest.raises(ConfigurationError, match=r"\(500, 0\) mm lies beyond the cavity"):
        inner_wall_point(anatomy, 0.5, 0.0)


def test_the_angle_limit_puts_the_shaft_on_its_cone(ports, rng):
    port = ports[0]
    for _ in range(50):
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        far_off = port.pivot + 0.12 * direction
        limited, acted = port.limit(far_off)
        offset = limited - port.pivot
        angle = math.degrees(math.acos(np.clip(offset @ port.axis / np.linalg.norm(offset), -1, 1)))
        if "box" in acted:
            continue  # the box moved it afterwards
        if "port_angle" in acted:
            assert angle == pytest.approx(MAX_PORT_ANGLE_DEG, abs=1e-9)
            # the clamp keeps the plane of the axis and the request (closed form: the nearest cone line)
            normal = np.cross(port.axis, direction)
            assert abs(offset @ normal) < 1e-12
        else:
            assert angle <= MAX_PORT_ANGLE_DEG + 1e-9 and np.allclose(limited, far_off)


def test_the_insertion_and_the_box_are_clamped_and_named(ports):
    port = ports[1]  # its shallowest tip is inside the box (the epigastric port's is above the box)
    shallow, acted = port.limit(port.pivot + 0.01 * port.axis)
    assert acted == ("insertion",) and np.linalg.norm(shallow - port.pivot) == pytest.approx(port.min_depth)
    deep, acted = port.limit(port.pivot + 0.9 * port.axis)
    assert "insertion" in acted and np.linalg.norm(deep - port.pivot) <= port.max_depth + 1e-12
    assert port.max_depth < WORKING_LENGTH
    inside, acted = port.limit(PORT_AIM)
    assert acted == () and np.array_equal(inside, PORT_AIM)  # a tip inside passes untouched
    assert np.all(deep >= port.box_low) and np.all(deep <= port.box_high)


def test_the_tip_pose_runs_along_the_shaft_and_rolls_about_it(ports):
    port = ports[1]
    pose0 = port.pose(PORT_AIM, 0.0)
    rotation = pose0[:3, :3]
    assert np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-12) and np.linalg.det(rotation) == pytest.approx(1.0)
    shaft = (PORT_AIM - port.pivot) / np.linalg.norm(PORT_AIM - port.pivot)
    assert np.allclose(rotation[:, 2], shaft) and np.array_equal(pose0[:3, 3], PORT_AIM)
    turned = port.pose(PORT_AIM, 0.3)[:3, :3]
    assert np.allclose(turned[:, 2], shaft)
    assert turned[:, 0] @ rotation[:, 0] == pytest.approx(math.cos(0.3))
    assert np.cross(rotation[:, 0], turned[:, 0]) @ shaft == pytest.approx(math.sin(0.3))


def test_bad_port_limits_are_refused():
    with pytest.raises(ConfigurationError, match="insertion"):
        InstrumentPort("PSM9", "", np.zeros(3), np.array([0.0, 0.0, 1.0]), min_depth=0.2, max_depth=0.1)
    with pytest.raises(ConfigurationError, match="angle limit 95"):
        InstrumentPort("PSM9", "", np.zeros(3), np.array([0.0, 0.0, 1.0]), max_angle_deg=95.0)
