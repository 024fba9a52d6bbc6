"""Camera-frame control and the handle's roll: the handle's directions are the picture's."""

import numpy as np
import pinocchio as pin
import pytest

from telemanip.engine.master import MasterMapping
from telemanip.model.endoscope_camera import EndoscopeCamera
from telemanip.model.trocar import default_trocar

WORKING_DISTANCE = 0.05


def camera_and_centre(kinematics, q, camera):
    """Endoscope camera pose (world) and the picture centre at the working distance (world)."""
    pose = camera.pose(kinematics.robot.frame_pose(q, "tip"))
    return pose, camera.picture_centre(pose, WORKING_DISTANCE)


def step_in_image(kinematics, optics_deg, handle_direction, own_axes):
    """Move the handle 5 mm along one of its axes in camera-frame mode; return the picture centre's move
    in the original image axes (x right, y down, z ahead) [m]."""
    camera = EndoscopeCamera(optics_deg)
    q0 = kinematics.home()
    pose0, centre0 = camera_and_centre(kinematics, q0, camera)
    mapping = MasterMapping(kinematics.trocar, kinematics.tip_position(q0), scale=0.2)
    handle = mapping.handle_on_tip()
    handle_rotation = pose0[:3, :3] if own_axes else np.eye(3)
    mapping.set_camera_frame(handle, pose0[:3, :3], handle_rotation)
    target = mapping.update(handle + 0.025 * handle_rotation @ np.asarray(handle_direction, float))
    solution = kinematics.solve_report(target, q0)
    assert not solution.limits_acted
    _, centre1 = camera_and_centre(kinematics, solution.q, camera)
    return pose0[:3, :3].T @ (centre1 - centre0), pose0[:3, :3].T @ (kinematics.trocar.to_world(target) - pose0[:3, 3])


@pytest.mark.parametrize("optics_deg", [0.0, 30.0])
@pytest.mark.parametrize("own_axes", [False, True])
def test_a_handle_step_along_the_image_x_moves_the_picture_centre_along_image_x(kinematics, optics_deg, own_axes):
    moved, tip_moved = step_in_image(kinematics, optics_deg, [1.0, 0.0, 0.0], own_axes)
    np.testing.assert_allclose(tip_moved, [0.005, 0.0, 0.0], atol=1e-12)  # the tip moves 0.2 x 25 mm along image x
    assert moved[0] > 0.005  # the view pivots about the trocar: the centre moves farther than the tip
    assert abs(moved[1]) < (1e-9 if optics_deg == 0.0 else 0.05) * moved[0]


def test_up_tilts_the_picture_up_and_forward_inserts(kinematics):
    moved, _ = step_in_image(kinematics, 0.0, [0.0, -1.0, 0.0], True)  # OpenCV up is -y
    assert moved[1] < -0.005 and abs(moved[0]) < 1e-9 * abs(moved[1])
    moved, tip_moved = step_in_image(kinematics, 0.0, [0.0, 0.0, 1.0], True)
    assert tip_moved[2] == pytest.approx(0.005, abs=1e-12)
    assert moved[2] == pytest.approx(0.005, abs=1e-9)  # along the shaft for 0 deg optics: an insertion


def test_world_frame_toggle_and_no_jump_on_switching():
    mapping = MasterMapping(default_trocar(), np.array([0.0, 0.0, 0.1]), scale=0.2)
    handle = mapping.handle_on_tip()
    camera = pin.utils.rotate("z", 0.7) @ pin.utils.rotate("x", 2.5)
    mapping.set_camera_frame(handle, camera)
    assert mapping.camera_frame
    np.testing.assert_array_equal(mapping.update(handle), [0.0, 0.0, 0.1])  # re-anchored: no jump
    mapping.set_camera_frame(handle + [0.01, 0.0, 0.0], None)
    before = mapping.target.copy()
    after = mapping.update(handle + [0.02, 0.0, 0.0])  # world mapping again: world x -> trocar x
    np.testing.assert_allclose(
        mapping.trocar.to_world(after) - mapping.trocar.to_world(before), [0.002, 0, 0], atol=1e-12
    )


def test_roll_is_the_handles_twist_about_the_shaft():
    mapping = MasterMapping(default_trocar(), np.array([0.0, 0.0, 0.1]))
    shaft = np.array([0.3, -0.2, -0.93])
    shaft /= np.linalg.norm(shaft)
    start = pin.utils.rotate("y", 0.4)
    assert mapping.roll_increment(start, shaft) == 0.0  # anchors
    twist = pin.AngleAxis(0.35, shaft).matrix()
    swing = pin.AngleAxis(0.5, np.cross(shaft, [1.0, 0.0, 0.0]) / np.linalg.norm(np.cross(shaft, [1.0, 0.0, 0.0])))
    assert mapping.roll_increment(swing.matrix() @ twist @ start, shaft) == pytest.approx(0.35, abs=1e-12)
    assert mapping.roll_increment(twist @ start, shaft) == pytest.approx(0.0, abs=1e-12)  # swing alone: no roll
    total = sum(mapping.roll_increment(pin.AngleAxis(0.35 + a, shaft).matrix() @ start, shaft) for a in (0.1, 0.2, 0.3))
    assert total == pytest.approx(0.3, abs=1e-12)
    mapping.set_clutch(True, mapping.handle_on_tip())
    assert mapping.roll_increment(pin.AngleAxis(2.0, shaft).matrix() @ start, shaft) == 0.0  # turns freely
    mapping.set_clutch(False, mapping.handle_on_tip())
    assert mapping.roll_increment(pin.AngleAxis(2.0, shaft).matrix() @ start, shaft) == 0.0  # re-anchored
    assert mapping.roll_increment(pin.AngleAxis(2.1, shaft).matrix() @ start, shaft) == pytest.approx(0.1, abs=1e-12)
