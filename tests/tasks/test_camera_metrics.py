"""The camera-following measures on scripted scopes and tips, against what each definition gives by hand."""

import math

import numpy as np
import pytest

from telemanip.autocamera.rule import level_rotation
from telemanip.model.endoscope_camera import EndoscopeCamera
from telemanip.tasks.camera_metrics import CameraFollowMetrics


def pose_at(tip: np.ndarray, roll: float = 0.0) -> np.ndarray:
    rotation = level_rotation(tip / np.linalg.norm(tip))
    c, s = math.cos(roll), math.sin(roll)
    pose = np.eye(4)
    pose[:3, :3] = rotation @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    pose[:3, 3] = tip
    return pose


TIP = np.array([0.0, 0.0, 0.07])
AHEAD = TIP + np.array([0.0, 0.0, 0.05])


def test_the_fractions_count_the_time_each_condition_held():
    metrics = CameraFollowMetrics(EndoscopeCamera())
    out = AHEAD + np.array([0.0, 0.2, 0.0])  # far outside the field stop
    for k in range(401):  # 4 s at 100 Hz: centred for 1 s, tips apart (one out) for 3 s
        t = k / 100
        right = AHEAD + [0.0, 0.005, 0.0] if t < 1.0 else out
        metrics.update(t, pose_at(TIP), AHEAD - [0.0, 0.005, 0.0], right)
    score = metrics.score()
    assert score.duration_s == pytest.approx(4.0)
    assert score.tools_in_view_fraction == pytest.approx(0.25)
    assert score.midpoint_centred_fraction == pytest.approx(0.25)  # the far tip pulls the midpoint off the centre
    assert score.worst_out_of_view_s == pytest.approx(3.0)
    assert score.camera_moves == 0 and score.camera_path_mm == 0.0
    assert score.horizon_tilt_deg_mean == pytest.approx(0.0, abs=1e-6)


def test_a_rolled_picture_shows_its_tilt():
    metrics = CameraFollowMetrics(EndoscopeCamera())
    for k in range(101):
        metrics.update(k / 100, pose_at(TIP, math.radians(20.0)), AHEAD, AHEAD)
    score = metrics.score()
    assert score.horizon_tilt_deg_mean == pytest.approx(20.0) and score.horizon_tilt_deg_max == pytest.approx(20.0)


def test_camera_moves_are_counted_once_each_and_the_path_only_while_moving(rng):
    metrics = CameraFollowMetrics(EndoscopeCamera())
    tip = TIP.copy()
    t = 0.0
    # rest 1 s, move 10 mm in 1 s, pause 0.1 s (the same motion), move 5 mm, rest 1 s, move 5 mm, rest
    plan = [(1.0, 0.0), (1.0, 0.01), (0.1, 0.0), (0.5, 0.005), (1.0, 0.0), (0.5, 0.005), (1.0, 0.0)]
    for duration, length in plan:
        for _ in range(int(round(duration * 100))):
            t += 0.01
            tip = tip + np.array([length / (duration * 100), 0.0, 0.0])
            jitter = 2e-6 * rng.normal(size=3)  # the servo's micrometre hunting: no motion, no path
            metrics.update(t, pose_at(tip + jitter), AHEAD, AHEAD)
    score = metrics.score()
    assert score.camera_moves == 2
    assert score.camera_path_mm == pytest.approx(20.0, abs=0.6)  # the moves' 20 mm, without the hunting
