"""The autocamera's rule against independent derivations: the camera model, the horizon measure, pinocchio's
quaternion, the centring geometry, and its dead zone, zoom, edge and motion limits on scripted tips."""

import math

import numpy as np
import pytest

from telemanip.autocamera.rule import (
    AutoCamera,
    AutoCameraSettings,
    level_rotation,
    picture_coordinates,
    quaternion_xyzw,
)
from telemanip.model.endoscope_camera import EndoscopeCamera
from telemanip.model.rotations import quaternion_xyzw as pinocchio_quaternion
from telemanip.tasks.trainer_metrics import horizon_tilt_deg

TIP = np.array([0.0, 0.0, 0.07])


def frame(tip: np.ndarray) -> np.ndarray:
    return level_rotation(tip / np.linalg.norm(tip))


def test_picture_coordinates_are_the_engines_camera_model(rng):
    camera = EndoscopeCamera()
    for _ in range(20):
        tip = np.array([0.0, 0.0, 0.06]) + 0.02 * rng.normal(size=3)
        rotation = frame(tip)
        points = tip + rotation @ np.array([0.0, 0.0, 0.05]) + 0.02 * rng.normal(size=(5, 3))
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = rotation, tip
        xy, depth = camera.image_coordinates(camera.pose(pose), points)
        ours = picture_coordinates(tip, rotation, points, camera.field_of_view_deg)
        assert np.allclose(ours[:, :2], xy, atol=1e-12) and np.allclose(ours[:, 2], depth, atol=1e-15)


def test_the_level_frame_has_no_horizon_tilt_and_its_quaternion_is_pinocchios(rng):
    for _ in range(20):
        shaft = np.array([0.0, 0.0, 1.0]) + 0.4 * rng.normal(size=3)
        rotation = level_rotation(shaft)
        assert np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-12) and np.linalg.det(rotation) > 0
        assert np.allclose(rotation[:, 2], shaft / np.linalg.norm(shaft))
        pose = np.eye(4)
        pose[:3, :3] = rotation
        assert horizon_tilt_deg(pose) == pytest.approx(0.0, abs=1e-6)
        ours, theirs = quaternion_xyzw(rotation), pinocchio_quaternion(rotation)
        assert min(np.abs(ours - theirs).max(), np.abs(ours + theirs).max()) < 1e-12  # q and -q are one rotation


def run(rule: AutoCamera, tip, left, right, seconds: float, rate: float = 100.0, t0: float = 0.0):
    """Feed fixed tips for ``seconds``, the scope tip following the commands exactly; returns commands and tip."""
    commands = []
    tip = np.asarray(tip, float)
    for k in range(int(seconds * rate)):
        command = rule.update(t0 + k / rate, tip, frame(tip), left, right)
        if command is not None:
            commands.append(command)
            tip = command.position
    return commands, tip


def test_inside_the_dead_zone_the_camera_holds(rng):
    rule = AutoCamera(AutoCameraSettings(still_time=100.0))
    view = frame(TIP)[:, 2]
    centre = TIP + 0.05 * view
    across = frame(TIP)[:, 0]
    # the midpoint 0.2 of the half height off the centre (inside the 0.25 zone)
    off = 0.2 * math.tan(math.radians(35.0)) * 0.05
    commands, _ = run(
        rule, TIP, centre + off * frame(TIP)[:, 1] - 0.01 * across, centre + off * frame(TIP)[:, 1] + 0.01 * across, 2.0
    )
    assert commands == []


def test_a_midpoint_out_of_the_dead_zone_is_recentred_at_its_distance_on_a_calm_path():
    settings = AutoCameraSettings(still_time=100.0)  # no zoom: the recentre alone
    rule = AutoCamera(settings)
    midpoint = np.array([0.02, 0.01, 0.12])
    left, right = midpoint + [0.0, -0.012, 0.0], midpoint + [0.0, 0.012, 0.0]
    start_depth = picture_coordinates(TIP, frame(TIP), midpoint[None], 70.0)[0, 2]
    commands, tip = run(rule, TIP, left, right, 6.0)
    assert commands and commands[0].reason == "recentre"
    positions = np.array([TIP] + [c.position for c in commands])
    speeds = np.linalg.norm(np.diff(positions, axis=0), axis=1) / 0.01
    assert speeds.max() <= settings.max_speed * (1 + 1e-9)
    velocities = np.diff(positions, axis=0) / 0.01
    accelerations = np.linalg.norm(np.diff(velocities, axis=0), axis=1) / 0.01
    assert accelerations.max() <= settings.max_acceleration * (1 + 1e-6)
    # closed form of the centring: the tip on the line from the trocar through the midpoint
    distance = float(np.clip(start_depth, settings.min_distance, settings.max_distance))
    expected = midpoint - distance * midpoint / np.linalg.norm(midpoint)
    assert np.linalg.norm(tip - expected) < 2e-4
    seen = picture_coordinates(tip, frame(tip), midpoint[None], 70.0)[0]
    assert math.hypot(seen[0], seen[1]) <= settings.recentre_to


def test_it_zooms_from_the_spread_only_when_the_tools_are_still():
    settings = AutoCameraSettings(edge_zoom=False)
    midpoint = TIP + np.array([0.0, 0.0, 0.05])  # centred, 50 mm ahead
    half = 0.03  # 60 mm apart: wider than the 45 % the zoom aims for at 50 mm
    left, right = midpoint - [0.0, half, 0.0], midpoint + [0.0, half, 0.0]
    wanted = half / (settings.spread_fraction * math.tan(math.radians(35.0)))
    moving = AutoCamera(settings)
    commands = []
    for k in range(300):  # the tools sway 1 mm at 1 Hz: 6 mm/s, above the 5 mm/s of still
        sway = np.array([0.001 * math.sin(2 * math.pi * k / 100), 0.0, 0.0])
        command = moving.update(k / 100, TIP, frame(TIP), left + sway, right + sway)
        commands += [command] if command is not None else []
    assert commands == []
    commands, tip = run(AutoCamera(settings), TIP, left, right, 8.0)
    assert commands[0].reason == "zoom"
    depth = picture_coordinates(tip, frame(tip), midpoint[None], 70.0)[0, 2]
    assert depth == pytest.approx(min(wanted, settings.max_distance), abs=2e-4)


def test_a_tip_near_the_edge_zooms_out_at_once_even_while_the_tools_move():
    midpoint = TIP + np.array([0.0, 0.0, 0.05])
    half = 0.8 * math.tan(math.radians(35.0)) * 0.05  # a tip at 0.8 of the half height: beyond the 0.75 edge
    left, right = midpoint - [0.0, half, 0.0], midpoint + [0.0, half, 0.0]
    for edge_zoom, expected in ((True, "edge"), (False, None)):
        rule = AutoCamera(AutoCameraSettings(edge_zoom=edge_zoom, still_time=100.0))
        first = None
        for k in range(100):
            sway = np.array([0.002 * math.sin(2 * math.pi * k / 50), 0.0, 0.0])
            command = rule.update(k / 100, TIP, frame(TIP), left + sway, right + sway)
            first = first or command
        assert (first.reason if first else None) == expected


def test_settings_out_of_range_are_refused():
    with pytest.raises(ValueError, match="max_speed = 0.2"):
        AutoCameraSettings(max_speed=0.2)
    with pytest.raises(ValueError, match="recentre_to"):
        AutoCameraSettings(recentre_to=0.5)


def test_the_levelling_rolls_at_most_its_rate():
    from telemanip.crtk.messages import rotation_of

    settings = AutoCameraSettings(still_time=100.0)
    rule = AutoCamera(settings)
    c, s = math.cos(math.radians(60.0)), math.sin(math.radians(60.0))
    rolled = frame(TIP) @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # the picture tilted 60 deg
    midpoint = np.array([0.02, 0.01, 0.12])  # off the centre: the rule moves
    tilts = []
    for k in range(5):
        command = rule.update(k / 100, TIP, rolled, midpoint - [0, 0.01, 0], midpoint + [0, 0.01, 0])
        pose = np.eye(4)
        pose[:3, :3] = rotation_of(command.orientation)
        tilts.append(horizon_tilt_deg(pose))
        rolled = pose[:3, :3]  # the scope turned as commanded
    steps = np.abs(np.diff([60.0, *tilts]))
    assert np.allclose(steps, settings.max_roll_rate_deg * 0.01, atol=0.02)  # 0.3 deg an update, not 60 at once


def test_commands_held_back_by_the_arm_restart_from_where_the_scope_is():
    rule = AutoCamera(AutoCameraSettings(still_time=100.0))
    midpoint = np.array([0.03, 0.02, 0.12])
    left, right = midpoint - [0, 0.01, 0], midpoint + [0, 0.01, 0]
    stuck = TIP.copy()  # the arm does not follow (a limit, the fixture): the scope stays here
    for k in range(400):
        command = rule.update(k / 100, stuck, frame(stuck), left, right)
        assert command is not None
        # never farther from the scope than the resync distance plus one step: the engine's 20 mm never reached
        assert np.linalg.norm(command.position - stuck) < 0.012 + 0.035 * 0.01 + 1e-9


def test_a_tilted_view_is_levelled_where_it_is_when_nothing_else_moves():
    from telemanip.crtk.messages import rotation_of

    settings = AutoCameraSettings()
    rule = AutoCamera(settings)
    c, s = math.cos(math.radians(40.0)), math.sin(math.radians(40.0))
    rotation = frame(TIP) @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    midpoint = TIP + 0.05 * rotation[:, 2]  # centred, 50 mm ahead, tools still: nothing to move for
    half = settings.spread_fraction * math.tan(math.radians(35.0)) * 0.05  # the spread the zoom wants at 50 mm
    left, right = midpoint - half * rotation[:, 0], midpoint + half * rotation[:, 0]
    tilts, positions = [], []
    for k in range(600):
        command = rule.update(k / 100, TIP, rotation, left, right)
        if command is None:
            break
        assert command.reason == "level" and np.array_equal(command.position, TIP)  # a roll where it is
        rotation = rotation_of(command.orientation)
        pose = np.eye(4)
        pose[:3, :3] = rotation
        tilts.append(horizon_tilt_deg(pose))
        positions.append(command.position)
    assert tilts[-1] <= settings.level_tolerance_deg + 0.2
    # rolled at most at its rate, about 40 deg at 15 deg/s: under 3 s
    assert np.abs(np.diff(tilts)).max() <= settings.max_roll_rate_deg * 0.01 + 1e-6
    assert len(tilts) < 300
