"""Aiming the scope at a clicked point: the point lands in the picture's centre at 40-60 mm, or the limit is named."""

import numpy as np
import pytest

from telemanip.engine.master import MasterLimits
from telemanip.engine.scope_aim import _carried, aim_at, centring_tip, pick_tissue
from telemanip.model.endoscope_camera import EndoscopeCamera


def camera_after(tip, shaft0, view_rotation0):
    """The camera pose after the scope moves to ``tip``, its roll carried without spin (the trocar solve's rule)."""
    u0 = shaft0
    u = tip / np.linalg.norm(tip)
    rotation = np.column_stack([_carried(view_rotation0[:, k], u0, u) for k in range(3)])
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = rotation, tip
    return pose


@pytest.mark.parametrize("optics", [0.0, 30.0])
def test_the_aimed_tip_puts_the_point_in_the_centre_at_the_distance(optics):
    camera = EndoscopeCamera(optics)
    tip_pose = np.eye(4)
    tip_pose[:3, 3] = [0.0, 0.0, 0.10]
    view_pose = camera.pose(tip_pose)
    point = np.array([0.015, -0.01, 0.16])
    tip = centring_tip(point, 0.05, tip_pose[:3, 2], view_pose[:3, 2])
    after = camera_after(tip, tip_pose[:3, 2], view_pose[:3, :3])
    xy, depth = camera.image_coordinates(after, point)
    assert np.hypot(*xy[0]) < 1e-9 and depth[0] == pytest.approx(0.05, abs=1e-9)
    assert abs(np.cross(tip / np.linalg.norm(tip), after[:3, 2] if optics == 0 else tip)).max() < 1e-9


def test_aim_prefers_50_mm_and_names_the_limit_that_refuses():
    limits = MasterLimits()
    axis = np.array([0.0, 0.0, 1.0])
    aim = aim_at(np.array([0.0, 0.0, 0.15]), axis, axis, limits)
    assert aim.distance == pytest.approx(0.05) and aim.tip == pytest.approx([0.0, 0.0, 0.10])
    # 70 mm deep: 50 mm away would put the tip at 20 mm, inside the 45 mm insertion limit; 25 mm is the most
    near = aim_at(np.array([0.0, 0.0, 0.07]), axis, axis, limits)
    assert near.distance == pytest.approx(0.025) and "insertion limit 45 mm" in near.note
    # 40 deg off the trocar axis: no distance helps
    far_off = np.array([np.sin(np.radians(40.0)), 0.0, np.cos(np.radians(40.0))]) * 0.15
    refused = aim_at(far_off, axis, axis, limits)
    assert refused.tip is None and "angle limit 25 deg" in refused.refusal
    # the fixture: every tip closer than the margin to tissue is refused, and it says so
    blocked = aim_at(np.array([0.0, 0.0, 0.15]), axis, axis, limits, clearance=lambda p: 0.001, margin=0.005)
    assert blocked.tip is None and "virtual fixture" in blocked.refusal


def test_pick_follows_the_ray_to_the_first_tissue():
    from telemanip.engine.patient import default_patient

    patient = default_patient()
    target = patient.targets[0].position  # on tissue, where a ray from the trocar first meets it
    hit = pick_tissue(patient.grid, np.zeros(3) + 0.045 * target / np.linalg.norm(target), target, patient.anatomy)
    assert hit == pytest.approx(target, abs=1e-4)
    assert pick_tissue(patient.grid, np.array([0.0, 0.0, 0.10]), np.array([0.0, 0.0, -1.0])) is None  # out the port
    # a steep ray leaves the grid's box before meeting tissue (the cavity wall reaches beyond it): cast on the meshes
    origin, u = np.array([0.0, 0.0, 0.10]), np.array([-0.388, 0.067, 0.919])
    u /= np.linalg.norm(u)
    hit = pick_tissue(patient.grid, origin, u, patient.anatomy)
    assert hit is not None and not patient.grid.contains(hit)
    inside = [bool(t.is_tissue(hit + 1e-3 * u)[0]) for t in patient.anatomy.tissues]
    before = [bool(t.is_tissue(hit - 1e-3 * u)[0]) for t in patient.anatomy.tissues]
    assert any(inside) and not any(before)
