"""Sweep trocar positions and tilts for the default scene (prints the best candidates).

For each port position (base frame) and tilt of the port axis about the base y axis,
solve the home target (100 mm insertion on the axis) from a few IK-branch seeds, then
every point of a 30 mm-radius sphere around it; score a candidate by the smallest
distance to a joint limit and the smallest |theta5| [deg] over the sphere.
Usage: ``python tools/place_trocar.py`` (about 10 s).
"""

import itertools

import numpy as np

from telemanip.model.robot import puma560
from telemanip.model.trocar import Trocar, TrocarLimits
from telemanip.model.trocar_kinematics import TrocarKinematics


def kinematics_at(robot, position: np.ndarray, tilt: float) -> TrocarKinematics:
    c, s = np.cos(tilt), np.sin(tilt)
    pose = np.eye(4)
    pose[:3, :3] = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]) @ np.diag([1.0, -1.0, -1.0])
    pose[:3, 3] = position
    limits = TrocarLimits(joint_margin_deg=0.0, wrist_margin_deg=0.0)
    return TrocarKinematics(robot, Trocar(pose=pose, limits=limits))


def main() -> None:
    robot = puma560()
    lower, upper = robot.joint_lower, robot.joint_upper
    directions = np.random.default_rng(0).normal(size=(60, 3))
    sphere = 0.03 * directions / np.linalg.norm(directions, axis=1)[:, None] + np.array([0.0, 0.0, 0.10])
    seeds = [np.array(s) for s in itertools.product([0.0], [0.4, 1.0], [-2.4, -3.3], [0.0], [-0.9], [0.0])]
    rows = []
    grid = itertools.product([0.42, 0.5, 0.58], [-0.05, 0.05, 0.15], [0.2, 0.28, 0.36], [0, 10, 20, 30])
    for x, y, z, tilt_deg in grid:
        kin = kinematics_at(robot, np.array([x, y, z]), np.radians(tilt_deg))
        for seed in seeds:
            try:
                home = kin.check_reachable(np.array([0.0, 0.0, 0.10]), seed)
            except Exception:
                continue
            joint_margin, wrist = np.inf, np.inf
            for point in sphere:
                solution = kin.solve_report(point, home)
                if solution.limits_acted:
                    joint_margin = -np.inf
                    break
                q = solution.q
                joint_margin = min(joint_margin, np.degrees(np.minimum(q - lower, upper - q).min()))
                wrist = min(wrist, np.degrees(abs(q[4])))
            rows.append((min(joint_margin, wrist), joint_margin, wrist, (x, y, z, tilt_deg), np.round(home, 2)))
    rows.sort(key=lambda row: -row[0])
    print("score[deg]  joint margin[deg]  min|theta5|[deg]  (x, y, z [m], tilt [deg])  home q [rad]")
    for row in rows[:8]:
        print(f"{row[0]:9.1f}  {row[1]:17.1f}  {row[2]:16.1f}  {row[3]}  {row[4].tolist()}")


if __name__ == "__main__":
    main()
