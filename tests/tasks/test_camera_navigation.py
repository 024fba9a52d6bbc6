"""The camera-navigation task: a scripted run scored against a hand computation, and `telemanip task`."""

import json

import numpy as np
import pytest

from telemanip.cli import main
from telemanip.errors import ConfigurationError
from telemanip.model.endoscope_camera import EndoscopeCamera
from telemanip.model.task_targets import TaskTarget
from telemanip.tasks.camera_navigation import CameraNavigationTask, TaskCriteria


def looking_down(x, y, z):
    """Tip pose at (x, y, z) [m] with the shaft (z) along the trocar z axis."""
    pose = np.eye(4)
    pose[:3, 3] = [x, y, z]
    return pose


A, B, C = looking_down(0.02, 0.0, 0.10), looking_down(0.0, 0.0, 0.10), looking_down(0.03, 0.0, 0.10)
TARGETS = [TaskTarget(1, "bowel", np.array([0.0, 0.0, 0.15])), TaskTarget(2, "liver", np.array([0.03, 0.0, 0.15]))]


def test_scripted_run_scores_as_computed_by_hand():
    task = CameraNavigationTask(TARGETS, EndoscopeCamera(0.0), TaskCriteria())
    for k in range(401):
        t = k / 100
        if k < 50:
            pose = A  # target 1 is 20 mm off the axis at 50 mm: 0.57 of the half height, not centred
        elif k < 200 or 240 <= k < 250:
            pose = B  # target 1 centred at 50 mm
        else:
            pose = C  # target 2 centred at 50 mm
        task.update(
            t,
            pose,
            1e-4 * (k % 7),
            fixture_acting=(10 <= k <= 12 or 300 <= k <= 305),
            limits_acting=k in (100, 101, 350),
        )
    score = task.score()
    # target 1: centred from 0.50 s, held 1 s -> done at 1.50 s, 1.50 s after the start
    # target 2: centred from 2.00 s, broken at 2.40 s, centred again from 2.50 s -> done at 3.50 s, 2.00 s later
    assert score.completed == 2 and score.finished
    assert score.target_times_s == pytest.approx([1.50, 2.00], abs=1e-12)
    assert score.total_time_s == pytest.approx(3.50, abs=1e-12)
    # path: A->B 20 mm at 0.50 s, B->C 30 mm at 2.00 s, C->B at 2.40 s, B->C at 2.50 s
    assert score.path_length_mm == pytest.approx(20.0 + 3 * 30.0, abs=1e-9)
    assert score.max_rcm_error_mm == pytest.approx(0.6, abs=1e-12)
    assert (score.fixture_hits, score.limit_hits) == (2, 2)


def test_distance_and_optics_are_part_of_being_centred():
    task = CameraNavigationTask(TARGETS, EndoscopeCamera(0.0))
    assert task.is_centred(looking_down(0.0, 0.0, 0.105), TARGETS[0])  # 45 mm
    assert not task.is_centred(looking_down(0.0, 0.0, 0.115), TARGETS[0])  # 35 mm: too close
    assert not task.is_centred(looking_down(0.0, 0.0, 0.085), TARGETS[0])  # 65 mm: too far
    assert not task.is_centred(looking_down(0.004, 0.0, 0.10), TARGETS[0])  # 0.114 of the half height
    assert task.is_centred(looking_down(0.0035, 0.0, 0.10), TARGETS[0])  # 0.0999
    angled = CameraNavigationTask(TARGETS, EndoscopeCamera(30.0))
    assert not angled.is_centred(B, TARGETS[0])  # a 30 deg scope looks 30 deg off the shaft
    tilted = B.copy()
    c, s = np.cos(np.radians(-30.0)), np.sin(np.radians(-30.0))
    tilted[:3, :3] = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    assert angled.is_centred(tilted, TARGETS[0])


def test_cli_scores_a_scripted_path_through_the_live_pipeline(tmp_path, capsys):
    from telemanip.engine.patient import default_patient

    patient = default_patient()

    def viewpoint(target):
        """The tip 50 mm short of the target on its ray from the trocar (the scope looks straight at it)."""
        p = target.position
        return p - 0.05 * p / np.linalg.norm(p)

    home = np.array([0.0, 0.0, 0.1])
    rows, last = ["t,x,y,z", "0,0,0,0.1"], home
    # home -> target 1 during 1.0-2.5 s, hold; -> target 2 during 4.0-5.5 s, hold to 7.0 s
    for start, goal in ((1.0, viewpoint(patient.targets[0])), (4.0, viewpoint(patient.targets[1]))):
        for s in np.linspace(0.0, 1.0, 21):
            blend = 10 * s**3 - 15 * s**4 + 6 * s**5
            p = last + blend * (goal - last)
            rows.append(f"{start + 1.5 * s:.4f},{p[0]:.7f},{p[1]:.7f},{p[2]:.7f}")
        last = goal
    rows.append(f"7.0,{last[0]:.7f},{last[1]:.7f},{last[2]:.7f}")
    path = tmp_path / "task.csv"
    path.write_text("\n".join(rows) + "\n")
    out = tmp_path / "score.json"
    assert main(["task", "--path", str(path), "--json", str(out)]) == 0
    score = json.loads(out.read_text())
    # each target is centred at the latest when its move ends (2.5 s, 5.5 s), never before its move
    # starts, and is done after a 1 s hold; target 3 is never visited
    assert score["completed"] == 2 and not score["finished"]
    done_1 = score["target_times_s"][0]
    done_2 = done_1 + score["target_times_s"][1]
    assert 1.0 + 1.0 < done_1 <= 2.5 + 1.0 + 0.05
    assert 4.0 + 1.0 < done_2 <= 5.5 + 1.0 + 0.05
    # the trocar is kept: 0.27 mm on the realistic servo loop (its 0.25 mm target is not met there,
    # see tests/controllers/test_controllers.py), 1 mm would be a fault
    assert score["max_rcm_error_mm"] < 0.5 and score["fixture_hits"] == 0
    # the trainer metrics the issue names, each a number (the jerk: measured, the path moved)
    for key in ("optimal_view_fraction", "horizon_tilt_deg_mean", "horizon_tilt_deg_max", "idle_time_s"):
        assert isinstance(score[key], float) and score[key] >= 0.0, key
    assert score["dimensionless_jerk"] > 0.0 and 0.0 <= score["score"] <= 100.0
    assert 0.0 < score["optimal_view_fraction"] < 1.0  # two targets centred and held, the transits not
    assert "targets 2/5" in capsys.readouterr().out
    assert main(["task", "--path", str(tmp_path / "missing.csv")]) == 2


def test_a_target_centred_when_the_task_starts_counts_only_after_the_scope_has_moved():
    # the scope already centres target 1 at 50 mm (an earlier click did it) and rests there 3 s;
    # at 3 s it inserts 2 mm (48 mm away: still centred), a move past the 1 mm first-move rule
    task = CameraNavigationTask(TARGETS, EndoscopeCamera(0.0), TaskCriteria())
    for k in range(501):
        t = k / 100
        task.update(t, B if k < 300 else looking_down(0.0, 0.0, 0.102), 0.0)
    score = task.score()
    # the hold starts at the move (3.00 s), not at the start: done 1 s later, 4.00 s after the start
    assert score.completed == 1
    assert score.target_times_s == pytest.approx([4.0], abs=1e-12)
    # nor was the view optimal before the move: samples 300-400 centred, each counting until the next
    assert score.optimal_view_fraction == pytest.approx(1.01 / 5.0, abs=1e-9)


def test_a_roll_of_angled_optics_is_a_move():
    # 30 deg optics: a roll about the shaft swings the view without moving the tip
    angled = CameraNavigationTask(TARGETS, EndoscopeCamera(30.0))
    tilted = B.copy()
    c, s = np.cos(np.radians(-30.0)), np.sin(np.radians(-30.0))
    tilted[:3, :3] = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])  # centres target 1
    rolled = B.copy()
    rolled[:3, :3] = np.array([[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]])  # 180 deg about the shaft
    angled.update(0.0, rolled, 0.0)
    assert not angled.moved
    angled.update(0.01, tilted, 0.0)  # the view's centre at 50 mm swung by 2 x 50 sin 30 = 50 mm
    assert angled.moved


def test_a_task_left_alone_times_out_after_the_idle_limit():
    # resting off target 1 (A: 0.57 of the half height off the centre) from the start
    task = CameraNavigationTask(TARGETS, EndoscopeCamera(0.0), TaskCriteria())
    for k in range(7001):
        task.update(k / 100, A, 0.0)
    score = task.score()
    # idle without a break for 60 s: the task ends there, and its figures are those of 60 s
    assert task.timed_out and not score.finished and score.timed_out
    assert score.total_time_s == pytest.approx(60.0, abs=1e-9)
    assert score.idle_time_s == pytest.approx(60.0, abs=1e-9)
    assert np.isnan(score.dimensionless_jerk)  # no movement: none to measure
    assert "idle 60.0 s of 60.0 s" in score.format_trainer() and "no movement" in score.format_trainer()
    assert score.to_dict()["timed_out"] and score.to_dict()["dimensionless_jerk"] is None


def test_a_click_that_aimed_the_scope_is_counted_as_an_assisted_move():
    task = CameraNavigationTask(TARGETS, EndoscopeCamera(0.0))
    task.update(0.0, A, 0.0)
    assert task.score().assisted_moves == 0 and "assisted" not in task.score().format_trainer()
    task.note_assisted_move()
    task.note_assisted_move()
    score = task.score()
    assert score.assisted_moves == 2 and score.to_dict()["assisted_moves"] == 2
    assert "assisted: 2 clicks aimed the scope" in score.format_trainer()


def test_the_first_move_and_the_idle_limit_are_checked():
    with pytest.raises(ConfigurationError):
        TaskCriteria(first_move=0.0)
    with pytest.raises(ConfigurationError):
        TaskCriteria(idle_timeout=-1.0)


def test_a_scope_left_alone_on_the_realistic_servo_loop_times_out_with_no_jerk(tmp_path):
    from telemanip.tasks.path_score import score_path

    # the master resting at home through the live pipeline (afsmc_ctc, realistic servo loop): the
    # servo's residual motion is all that moves; a 5 s idle limit instead of 60 s keeps the run short
    path = tmp_path / "rest.csv"
    path.write_text("t,x,y,z\n0,0,0,0.1\n10,0,0,0.1\n")
    score = score_path(str(path), "afsmc_ctc", criteria=TaskCriteria(idle_timeout=5.0))
    # idle from the first sample to the limit (the tip slower than 1 mm/s throughout: its raw speed at
    # 100 Hz stays under 0.9 mm/s at rest, docs/task.md), and the task ended there
    assert score.timed_out and score.completed == 0
    assert score.total_time_s == pytest.approx(5.0, abs=0.011) and score.idle_time_s == pytest.approx(5.0, abs=0.011)
    # no movement, so no dimensionless jerk (it read 2.4e10 after 61 s, the servo's noise over a
    # near-zero peak speed); and JSON null, not a figure
    assert np.isnan(score.dimensionless_jerk) and score.to_dict()["dimensionless_jerk"] is None
    assert not score.passed["dimensionless_jerk"] and "no movement" in score.format_trainer()
