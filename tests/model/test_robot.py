"""The PUMA 560 model against Corke's toolbox, an independent DH derivation and pinocchio identities."""

import json
import re
from pathlib import Path

import dh_dynamics as dh
import numpy as np
import pinocchio as pin
import pytest
import trimesh

from telemanip.errors import ConfigurationError
from telemanip.model.endoscope import Endoscope, solid_cylinder_inertia
from telemanip.model.robot import ASSET_DIR, puma560

REFERENCE = json.loads((Path(__file__).parents[1] / "data" / "corke_puma560_reference.json").read_text())
CASES = REFERENCE["cases"]
RELATIVE = 1e-6  # the agreement target


def relative_error(mine: np.ndarray, theirs: np.ndarray) -> float:
    return float(np.abs(mine - theirs).max() / max(np.abs(theirs).max(), 1e-12))


@pytest.mark.parametrize("case", CASES, ids=[c["label"] for c in CASES])
def test_bare_arm_matches_corke_toolbox(arm, case):
    q, v, a = (np.array(case[k]) for k in ("q", "v", "a"))
    assert relative_error(arm.mass_matrix(q), np.array(case["inertia"])) < RELATIVE
    assert relative_error(arm.gravity(q), np.array(case["gravity"])) < RELATIVE
    assert relative_error(arm.inverse_dynamics(q, v, a), np.array(case["rne"])) < RELATIVE
    assert relative_error(arm.frame_pose(q, "wrist"), np.array(case["fkine"])) < RELATIVE


def test_reference_covers_the_named_configurations(arm):
    labels = {c["label"].split("/")[0] for c in CASES}
    assert {"qz", "qr", "qs", "qn"} <= labels
    for case in CASES:
        name = case["label"].split("/")[0]
        if name in arm.q_named:
            np.testing.assert_allclose(case["q"], arm.q_named[name], atol=1e-12)


def test_published_gravity_at_qn(arm):
    # Corke & Armstrong-Helouvry's check value, quoted in DESIGN.md section 2.
    expected = np.array([0.0, 31.6399, 6.0351, 0.0, 0.0283, 0.0])
    np.testing.assert_allclose(arm.gravity(arm.q_named["qn"]), expected, atol=5e-5)


def test_bare_arm_matches_independent_dh_newton_euler(arm, rng):
    lower, upper = arm.joint_lower, arm.joint_upper
    for _ in range(20):
        q = rng.uniform(lower, upper)
        v = rng.uniform(-2.0, 2.0, 6)
        a = rng.uniform(-5.0, 5.0, 6)
        assert relative_error(arm.inverse_dynamics(q, v, a), dh.rne(q, v, a)) < 1e-9
        assert relative_error(arm.mass_matrix(q), dh.inertia_matrix(q)) < 1e-9
        assert relative_error(arm.gravity(q), dh.gravity_torque(q)) < 1e-9
        np.testing.assert_allclose(arm.frame_pose(q, "wrist"), dh.forward_kinematics(q), atol=1e-12)


def test_mass_matrix_carries_reflected_motor_inertia(arm):
    # At qz the rigid-body diagonal is positive, so M_jj exceeds Jm G^2 by a positive amount.
    armature = dh.JM * dh.G**2
    np.testing.assert_allclose(arm.drive.armature, armature, rtol=1e-12)
    M = arm.mass_matrix(np.zeros(6))
    assert np.all(np.diag(M) > armature)


@pytest.mark.parametrize("tool", [None, "endoscope"])
def test_pinocchio_identities(tool, rng):
    robot = puma560(tool=None) if tool is None else puma560()
    for _ in range(10):
        q = rng.uniform(robot.joint_lower, robot.joint_upper)
        v = rng.uniform(-1.5, 1.5, 6)
        a = rng.uniform(-3.0, 3.0, 6)
        tau = rng.uniform(-20.0, 20.0, 6)
        M = robot.mass_matrix(q)
        N = robot.rigid_body_torque(q, v, np.zeros(6))
        np.testing.assert_allclose(robot.rigid_body_torque(q, v, a), M @ a + N, atol=1e-9)
        np.testing.assert_allclose(M, M.T, atol=1e-14)
        assert np.linalg.eigvalsh(M).min() > 0.0
        # aba with friction removed from tau equals M^-1 (tau - N - friction)
        expected = np.linalg.solve(M, tau - N - robot.friction_torque(v))
        np.testing.assert_allclose(robot.forward_dynamics(q, v, tau), expected, atol=1e-9)
        np.testing.assert_allclose(robot.inverse_dynamics(q, v, robot.forward_dynamics(q, v, tau)), tau, atol=1e-9)


def test_friction_follows_corke_convention(arm):
    v = np.array([0.5, -0.5, 0.0, 1.0, -1.0, 0.0])
    np.testing.assert_allclose(arm.friction_torque(v), dh.friction(v), rtol=1e-12)
    assert np.all(arm.friction_torque(np.zeros(6)) == 0.0)  # zero at rest in the reference model
    smooth = arm.friction_torque(np.full(6, 1.0), smoothing=1e-3)
    np.testing.assert_allclose(smooth, arm.friction_torque(np.full(6, 1.0)), rtol=1e-9)


STANDARD_GRAVITY = 9.81  # [m/s^2], pinocchio's default model gravity, along -z of the base


def _weight_torque(robot, q, point, mass, h=1e-5):
    """J^T m g of a ``mass`` [kg] at ``point`` in the wrist frame [m]: the torque that holds its weight [N m].

    The point's Jacobian by central differences of its world position, independent of pinocchio's.
    """

    def world(q):
        pose = robot.frame_pose(q, "wrist")
        return pose[:3, :3] @ point + pose[:3, 3]

    jacobian = np.column_stack([(world(q + h * e) - world(q - h * e)) / (2 * h) for e in np.eye(6)])
    return jacobian.T @ (mass * np.array([0.0, 0.0, STANDARD_GRAVITY]))


def test_endoscope_geometry_and_inertia(robot):
    scope = robot.tool
    T_wrist = robot.frame_pose(robot.q_named["qn"], "wrist")
    T_tip = robot.frame_pose(robot.q_named["qn"], "tip")
    np.testing.assert_allclose(T_tip[:3, :3], T_wrist[:3, :3], atol=1e-12)
    np.testing.assert_allclose(T_tip[:3, 3], T_wrist[:3, 3] + scope.tip_z * T_wrist[:3, 2], atol=1e-12)
    assert 0.30 <= scope.length <= 0.45
    assert scope.shaft_diameter == pytest.approx(0.010)
    # Closed-form cylinder inertia against trimesh's mesh integration (independent).
    mesh = trimesh.creation.cylinder(radius=0.02, height=0.06, sections=512)
    mesh.density = 0.25 / mesh.volume
    np.testing.assert_allclose(np.diag(mesh.moment_inertia), solid_cylinder_inertia(0.25, 0.02, 0.06), rtol=1e-3)
    # The tool adds its weight: at qn gravity differs from the bare arm's by J_c^T m g of each of
    # its two cylinders, J_c the Jacobian of the cylinder's centre of mass in the wrist frame.
    arm = puma560(tool=None)
    q = robot.q_named["qn"]
    extra = robot.gravity(q) - arm.gravity(q)
    expected = sum(_weight_torque(robot, q, com, mass) for mass, com, _ in scope.bodies())
    # central differences: truncation h^2/6 times the third derivative, about 1e-11 m/rad at
    # h = 1e-5 rad and a 1 m reach, and rounding eps |p| / h, 1e-11 m/rad; times m g (under 10 N)
    # that is 1e-10 N m
    np.testing.assert_allclose(extra, expected, rtol=0, atol=1e-9)
    assert np.abs(expected).max() > 0.5  # a moment worth telling from zero


def test_code_built_endoscope_equals_its_urdf(robot, rng):
    model = pin.buildModelFromUrdf(str(ASSET_DIR / "puma560_endoscope.urdf"))
    model.armature = robot.drive.armature.copy()
    data = model.createData()
    tip = model.getFrameId("tip")
    for _ in range(5):
        q = rng.uniform(robot.joint_lower, robot.joint_upper)
        np.testing.assert_allclose(pin.crba(model, data, q), robot.mass_matrix(q), atol=1e-12)
        np.testing.assert_allclose(pin.computeGeneralizedGravity(model, data, q), robot.gravity(q), atol=1e-12)
        pin.framesForwardKinematics(model, data, q)
        np.testing.assert_allclose(data.oMf[tip].homogeneous, robot.frame_pose(q, "tip"), atol=1e-12)


def test_perturbed_is_reproducible_and_bounded(robot):
    q = robot.q_named["qn"]
    first = robot.perturbed(0.2, seed=3)
    again = robot.perturbed(0.2, seed=3)
    other = robot.perturbed(0.2, seed=4)
    np.testing.assert_array_equal(first.mass_matrix(q), again.mass_matrix(q))
    assert not np.allclose(first.mass_matrix(q), other.mass_matrix(q))
    for i in range(1, 7):
        ratio = first.model.inertias[i].mass / robot.model.inertias[i].mass if robot.model.inertias[i].mass else 1.0
        assert 0.8 <= ratio <= 1.2
    assert robot.perturbed(0.0, seed=9).mass_matrix(q) == pytest.approx(robot.mass_matrix(q), abs=1e-14)
    loaded = robot.perturbed(0.0, seed=0, payload_mass=0.5)
    # a point load of 0.5 kg at the tip adds J_tip^T m g (tolerance as in the tool's check)
    tip = np.array([0.0, 0.0, robot.tool.tip_z])
    np.testing.assert_allclose(loaded.gravity(q) - robot.gravity(q), _weight_torque(robot, q, tip, 0.5), atol=1e-9)
    with pytest.raises(ConfigurationError, match="1.5"):
        robot.perturbed(1.5)


def test_bad_inputs_name_the_value(robot):
    with pytest.raises(ConfigurationError, match="'nose'"):
        robot.frame_pose(np.zeros(6), "nose")
    with pytest.raises(ConfigurationError, match="0.8"):
        Endoscope(length=0.8)
    with pytest.raises(ConfigurationError, match="payload"):
        puma560(tool=None).perturbed(0.1, payload_mass=1.0)


NUMBER = re.compile(r"-?\d+(?:\.\d+)?(?:e-?\d+)?")


def assert_same_urdf(committed: str, rebuilt: str, name: str) -> None:
    """Same text but for the numbers, which agree to the rounding of their few operations.

    Each number is a parameter or a handful of IEEE operations on parameters (a product, a
    radians(), a rotation's angles); libm and numpy's SIMD loops may round each at most one unit
    in the last place differently on another CPU: 4 u relative (u = 1.1e-16), and 1e-15 absolute
    for the zeros a rotation's rounding leaves.
    """
    assert NUMBER.sub("#", committed) == NUMBER.sub("#", rebuilt), f"{name}: the text differs from its generator"
    ours = np.array([float(x) for x in NUMBER.findall(rebuilt)])
    theirs = np.array([float(x) for x in NUMBER.findall(committed)])
    np.testing.assert_allclose(ours, theirs, rtol=4 * np.finfo(float).eps / 2, atol=1e-15, err_msg=name)


def stl_records(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """(n, 12) float32 normals and vertices and (n,) attribute words of a binary STL."""
    count = int(np.frombuffer(data, np.uint32, 1, 80)[0])
    records = np.frombuffer(data, np.dtype([("floats", "<f4", 12), ("attribute", "<u2")]), count, 84)
    assert len(data) == 84 + 50 * count
    return records["floats"], records["attribute"]


def test_assets_rebuild_to_the_rounding_of_their_arithmetic(tmp_path):
    """The committed URDFs and meshes are what their generator writes on this machine.

    The STL files hold float32: the generator's doubles, equal on every machine up to a few units
    in the last place of a double, round to float32 values at most one float32 step apart, so each
    mesh is compared to one float32 ulp at its largest coordinate.
    """
    from telemanip.model.urdf_builder import build_assets

    written = build_assets(tmp_path)
    assert len(written) >= 11
    for path in written:
        committed = ASSET_DIR / path.relative_to(tmp_path)
        if path.suffix == ".urdf":
            assert_same_urdf(committed.read_text(), path.read_text(), committed.name)
            continue
        theirs, their_attributes = stl_records(committed.read_bytes())
        ours, our_attributes = stl_records(path.read_bytes())
        assert ours.shape == theirs.shape and np.array_equal(our_attributes, their_attributes), committed.name
        step = float(np.spacing(np.abs(theirs).max()))
        np.testing.assert_allclose(ours, theirs, rtol=0.0, atol=step, err_msg=committed.name)


def test_visual_meshes_load_with_pinocchio():
    model, collision, visual = pin.buildModelsFromUrdf(str(ASSET_DIR / "puma560_endoscope.urdf"), str(ASSET_DIR))
    names = {g.name.rsplit("_", 1)[0] for g in visual.geometryObjects}
    assert {"base_link", "link1", "link6", "endoscope_shaft"} <= names
