"""Write the PUMA 560 URDFs and meshes under ``assets/puma560/`` from the published parameters.

Run ``python -m telemanip.model.urdf_builder`` to rebuild; the output is byte-for-byte
reproducible (a test rebuilds it into a temporary folder and compares).

URDF cannot place a link frame after a joint's own rotation, so each URDF link
frame is the *joint* frame: link ``i`` sits at DH frame ``i-1`` turned by
``theta_i``. The fixed DH part ``Tz(d_i) Tx(a_i) Rx(alpha_i)`` then appears as the
origin of joint ``i+1``, of link ``i``'s inertial frame and of its visual, so that
masses and meshes stay expressed in DH frame ``i`` as published.
"""

import json
import math
from pathlib import Path

import numpy as np

from telemanip.model import puma560_parameters as P
from telemanip.model.asset_files import ASSET_ROOT
from telemanip.model.endoscope import Endoscope
from telemanip.model.meshes import link_meshes

ASSET_DIR = ASSET_ROOT / "puma560"
ARM_URDF = "puma560.urdf"
ENDOSCOPE_URDF = "puma560_endoscope.urdf"
DRIVE_FILE = "drive.json"

_COLOURS = {
    "base": "0.30 0.32 0.36 1",
    "link1": "0.85 0.85 0.82 1",
    "link2": "0.85 0.85 0.82 1",
    "link3": "0.85 0.85 0.82 1",
    "link4": "0.55 0.57 0.60 1",
    "link5": "0.55 0.57 0.60 1",
    "link6": "0.35 0.36 0.38 1",
    "endoscope_head": "0.15 0.15 0.17 1",
    "endoscope_shaft": "0.78 0.80 0.84 1",
}


def _num(value: float) -> str:
    """Shortest text that reads back as the same float (so rebuilds are identical)."""
    value = float(value)
    return "0" if value == 0.0 else repr(value)


def _vec(values) -> str:
    return " ".join(_num(v) for v in values)


def _rot_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _dh_fixed_offset(i: int) -> tuple[np.ndarray, tuple[float, float, float]]:
    """Translation and rpy of Tz(d_i) Tx(a_i) Rx(alpha_i) for joint index i (0-based)."""
    return np.array([P.DH_A[i], 0.0, P.DH_D[i]]), (P.DH_ALPHA[i], 0.0, 0.0)


def _inertial(mass: float, com: np.ndarray, rpy, principal) -> str:
    ixx, iyy, izz = principal
    return (
        "    <inertial>\n"
        f'      <origin xyz="{_vec(com)}" rpy="{_vec(rpy)}"/>\n'
        f'      <mass value="{_num(mass)}"/>\n'
        f'      <inertia ixx="{_num(ixx)}" ixy="0" ixz="0" iyy="{_num(iyy)}" iyz="0" izz="{_num(izz)}"/>\n'
        "    </inertial>\n"
    )


def _visual(name: str, xyz, rpy) -> str:
    return (
        "    <visual>\n"
        f'      <origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/>\n'
        f'      <geometry><mesh filename="meshes/{name}.stl"/></geometry>\n'
        f'      <material name="{name}_material"><color rgba="{_COLOURS[name]}"/></material>\n'
        "    </visual>\n"
    )


def _fixed_joint(name: str, parent: str, child: str, xyz) -> str:
    return (
        f'  <joint name="{name}" type="fixed">\n'
        f'    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
        f'    <origin xyz="{_vec(xyz)}" rpy="0 0 0"/>\n'
        "  </joint>\n"
    )


def _arm_body(drive: dict) -> str:
    """Links and joints of the bare arm, up to and including the ``wrist`` frame."""
    gear = np.abs(np.array(drive["gear_ratio"]))
    effort = np.array(drive["motor_peak_torque_N_m"]) * gear
    velocity = np.array(drive["motor_max_speed_rad_per_s"]) / gear
    parts = ['  <link name="base_link">\n', _visual("base", (0, 0, 0), (0, 0, 0)), "  </link>\n"]
    parent = "base_link"
    joint_origin = (np.zeros(3), (0.0, 0.0, 0.0))
    for i in range(6):
        link = f"link{i + 1}"
        lower, upper = (math.radians(x) for x in P.JOINT_LIMITS_DEG[i])
        parts.append(
            f'  <joint name="joint{i + 1}" type="revolute">\n'
            f'    <parent link="{parent}"/>\n    <child link="{link}"/>\n'
            f'    <origin xyz="{_vec(joint_origin[0])}" rpy="{_vec(joint_origin[1])}"/>\n'
            '    <axis xyz="0 0 1"/>\n'
            f'    <limit lower="{_num(lower)}" upper="{_num(upper)}" '
            f'effort="{_num(round(effort[i], 6))}" velocity="{_num(round(velocity[i], 6))}"/>\n'
            "  </joint>\n"
        )
        offset, rpy = _dh_fixed_offset(i)
        com = offset + _rot_x(P.DH_ALPHA[i]) @ np.array(P.LINK_COM[i])
        parts.append(f'  <link name="{link}">\n')
        parts.append(_inertial(P.LINK_MASS[i], com, rpy, P.LINK_INERTIA[i]))
        parts.append(_visual(link, offset, rpy))
        parts.append("  </link>\n")
        parent = link
        joint_origin = (offset, rpy)
    # DH frame 6 (the wrist centre) is link 6's frame composed with the last fixed offset.
    parts.append('  <link name="wrist"/>\n')
    parts.append(
        '  <joint name="wrist_fixed" type="fixed">\n'
        '    <parent link="link6"/>\n    <child link="wrist"/>\n'
        f'    <origin xyz="{_vec(joint_origin[0])}" rpy="{_vec(joint_origin[1])}"/>\n'
        "  </joint>\n"
    )
    return "".join(parts)


def _endoscope_body(scope: Endoscope) -> str:
    """Fixed links of the endoscope under ``wrist``: flange, head, shaft and tip frames."""
    parts = [_fixed_joint("flange_fixed", "wrist", "flange", (0, 0, scope.flange_z)), '  <link name="flange"/>\n']
    for name, (mass, com, principal) in zip(("endoscope_head", "endoscope_shaft"), scope.bodies(), strict=True):
        parts.append(_fixed_joint(f"{name}_fixed", "wrist", name, (0, 0, 0)))
        parts.append(f'  <link name="{name}">\n')
        parts.append(_inertial(mass, com, (0, 0, 0), principal))
        parts.append(_visual(name, (0, 0, 0), (0, 0, 0)))
        parts.append("  </link>\n")
    parts.append(_fixed_joint("tip_fixed", "wrist", "tip", (0, 0, scope.tip_z)))
    parts.append('  <link name="tip"/>\n')
    return "".join(parts)


def _document(name: str, body: str) -> str:
    return (
        '<?xml version="1.0"?>\n'
        "<!-- Generated by telemanip.model.urdf_builder from telemanip/model/puma560_parameters.py and drive.json;\n"
        "     do not edit by hand. Standard-DH PUMA 560 (Corke & Armstrong-Helouvry 1994). -->\n"
        f'<robot name="{name}">\n{body}</robot>\n'
    )


def build_assets(out_dir: Path = ASSET_DIR) -> list[Path]:
    """Write the URDFs and STL meshes into ``out_dir``.

    Args:
        out_dir: target folder; ``drive.json`` is read from :data:`ASSET_DIR`.

    Returns:
        The paths written.
    """
    drive = json.loads((ASSET_DIR / DRIVE_FILE).read_text())
    out_dir = Path(out_dir)
    (out_dir / "meshes").mkdir(parents=True, exist_ok=True)
    scope = Endoscope()
    written = []
    arm = _arm_body(drive)
    for filename, robot_name, body in (
        (ARM_URDF, "puma560", arm),
        (ENDOSCOPE_URDF, "puma560_endoscope", arm + _endoscope_body(scope)),
    ):
        path = out_dir / filename
        path.write_text(_document(robot_name, body))
        written.append(path)
    for name, mesh in {**link_meshes(), **scope.meshes()}.items():
        path = out_dir / "meshes" / f"{name}.stl"
        path.write_bytes(mesh.export(file_type="stl"))
        written.append(path)
    return written


if __name__ == "__main__":
    for written_path in build_assets():
        print(written_path)
