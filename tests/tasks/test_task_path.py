"""The shipped camera-task path: its generator's output, read by the CLI's reader, under the live speed limits,
levelling the horizon, and scoring as a competent camera holder's run through the live pipeline."""

import inspect

import numpy as np

from telemanip.cli.arguments import shipped_paths
from telemanip.cli.task import DEFAULT_TASK_PATH
from telemanip.engine.live_reference import MAX_ROLL_SPEED
from telemanip.engine.patient import default_patient
from telemanip.engine.session import RECORD_RATE_HZ, TeleopSession
from telemanip.model.endoscope_camera import EndoscopeCamera
from telemanip.sim.trajectory import PathTrajectory
from telemanip.tasks.path_score import score_path
from telemanip.tasks.task_path import PEAK_SPEED, ROLL_PEAK_SPEED, START_REST_S, camera_task_csv, default_kinematics
from telemanip.tasks.trainer_metrics import horizon_tilt_deg

#: The shipped path's score through the live pipeline (afsmc_ctc, the realistic servo loop), at least.
#: Measured 86.85 at plant seeds 0, 1 and 2 (the same to 0.01: the seeds move only the jerk, 5.8e6-6.2e6,
#: which passes on all three; the other figures agree to the 10 ms sample), rounded down to the whole point
#: the command prints. The path before issue 40 scored 65.1-65.5 on the same seeds.
COMPETENT_SCORE = 86.0


def test_the_shipped_path_is_its_generators_output_at_the_recorders_rate_under_the_speed_limit():
    shipped = shipped_paths()[DEFAULT_TASK_PATH]
    text = shipped.read_text()
    assert text == camera_task_csv(default_patient())  # made by our own code, nothing edited by hand
    path = PathTrajectory.from_text(text, str(shipped))  # the reader of run --scenario path and task
    assert text.splitlines()[0] == "t,x,y,z,roll"
    # the recorder's 50 Hz rows; its times are written to 0.1 ms, 0.02 s is exact in that format
    np.testing.assert_allclose(np.diff(path.times), 1.0 / RECORD_RATE_HZ, rtol=0.0, atol=1e-12)
    # each move peaks at PEAK_SPEED (minimum jerk: 1.875 x length / time); rows rounded to 0.1 um
    # add at most 2e-7 m / 0.02 s = 1e-5 m/s to a finite difference
    speed = np.linalg.norm(np.diff(path.points, axis=0), axis=1) / np.diff(path.times)
    assert speed.max() <= PEAK_SPEED + 1e-5
    limit = inspect.signature(TeleopSession).parameters["max_tip_speed"].default
    assert PEAK_SPEED < limit  # so the live speed limit never acts on it
    # the roll likewise, under the roll filter's limit (rows rounded to 1e-6 rad: 1e-4 rad/s)
    roll_rate = np.abs(np.diff(path.rolls)) / np.diff(path.times)
    assert roll_rate.max() <= ROLL_PEAK_SPEED + 1e-4 and ROLL_PEAK_SPEED < MAX_ROLL_SPEED


def test_the_shipped_path_levels_the_horizon_and_keeps_it_level_as_the_shaft_pivots():
    # the path's rows through the arm's own kinematics (the live solve carries the roll without spin), each
    # rolled by the path's roll: after the first levelling turn the patient's head is straight up in the picture
    path = PathTrajectory.from_csv(shipped_paths()[DEFAULT_TASK_PATH])
    kinematics = default_kinematics()
    camera = EndoscopeCamera.of(kinematics.robot.tool, 0.0)
    to_trocar = np.linalg.inv(kinematics.trocar.pose)
    q, tilts = kinematics.home(), []
    for tip, roll in zip(path.points, path.rolls, strict=True):
        q = kinematics.solve(tip, q)
        rolled, refused = kinematics.roll_about_shaft(q, roll)
        assert refused is None  # inside the wrist's limits all the way
        tilts.append(horizon_tilt_deg(camera.pose(to_trocar @ kinematics.robot.frame_pose(rolled, "tip"))))
    tilts = np.array(tilts)
    assert tilts[0] > 60.0  # home: the head 61 deg from the picture's top (docs/task.md)
    turned = START_REST_S + 1.875 * np.radians(tilts[0]) / ROLL_PEAK_SPEED  # a minimum-jerk turn at its peak speed
    assert tilts[path.times >= turned].max() < 0.01  # measured 3e-5 deg
    assert np.all(np.diff(tilts[path.times <= turned]) <= 1e-6)  # the turn only ever levels


def test_the_shipped_path_scores_as_a_competent_camera_holders_run():
    # the path through the live pipeline, as `telemanip task` runs it (about 15 s simulated; 9 s of CPU)
    score = score_path(str(shipped_paths()[DEFAULT_TASK_PATH]))
    assert score.finished and score.fixture_hits == 0 and score.limit_hits == 0
    assert score.score >= COMPETENT_SCORE, score.format_trainer()
    # every metric passes but two: the max tilt, out of reach from the home pose's 61 deg for any path
    # (the ceiling says so), and the optimal view, which a 1 s hold per target and smooth moves under the
    # 50 mm/s limit keep under 50 % (docs/task.md)
    failed = {key for key, passed in score.passed.items() if not passed}
    assert failed == {"horizon_tilt_deg_max", "optimal_view_fraction"}, score.format_trainer()
    assert score.score_ceiling < 100.0 and score.format_ceiling()
    assert score.horizon_tilt_deg_mean < 10.0 and score.optimal_view_fraction > 0.35  # measured 7.5 deg, 36 %
    # the trocar kept as by the path before it (0.18 mm): measured 0.19 mm
    assert score.max_rcm_error_mm < 0.3
