"""The shipped camera-task path: its generator's output, read by the CLI's reader, under the live speed limit."""

import inspect

import numpy as np

from telemanip.cli.arguments import shipped_paths
from telemanip.cli.task import DEFAULT_TASK_PATH
from telemanip.engine.patient import default_patient
from telemanip.engine.session import RECORD_RATE_HZ, TeleopSession
from telemanip.sim.trajectory import PathTrajectory
from telemanip.tasks.task_path import PEAK_SPEED, camera_task_csv


def test_the_shipped_path_is_its_generators_output_at_the_recorders_rate_under_the_speed_limit():
    shipped = shipped_paths()[DEFAULT_TASK_PATH]
    text = shipped.read_text()
    assert text == camera_task_csv(default_patient())  # made by our own code, nothing edited by hand
    path = PathTrajectory.from_text(text, str(shipped))  # the reader of run --scenario path and task
    assert text.splitlines()[0] == "t,x,y,z"
    # the recorder's 50 Hz rows; its times are written to 0.1 ms, 0.02 s is exact in that format
    np.testing.assert_allclose(np.diff(path.times), 1.0 / RECORD_RATE_HZ, rtol=0.0, atol=1e-12)
    # each move peaks at PEAK_SPEED (minimum jerk: 1.875 x length / time); rows rounded to 0.1 um
    # add at most 2e-7 m / 0.02 s = 1e-5 m/s to a finite difference
    speed = np.linalg.norm(np.diff(path.points, axis=0), axis=1) / np.diff(path.times)
    assert speed.max() <= PEAK_SPEED + 1e-5
    limit = inspect.signature(TeleopSession).parameters["max_tip_speed"].default
    assert PEAK_SPEED < limit  # so the live speed limit never acts on it
