"""The examples run as a newcomer runs them: as scripts, from another folder, to their last line.

Each gets short arguments (a fraction of a second of simulated time, few trials) so the three
take about 30 s together; what they print and write is checked, not only their exit status.
"""

import subprocess
import sys
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def run_example(name: str, *args: str, cwd: Path) -> str:
    completed = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *args], cwd=cwd, capture_output=True, text=True, timeout=600
    )
    assert completed.returncode == 0, completed.stderr
    return completed.stdout


def test_add_a_law_runs_its_law_single_batched_and_in_a_sweep(tmp_path):
    out = run_example("add_a_law.py", "--duration", "0.4", cwd=tmp_path)
    assert "one trial:" in out and out.count("batch trial:") == 3
    assert "sweep:       pd_ctc" in out and "sweep:       pid_ctc" in out


def test_sweep_gains_writes_its_figure(tmp_path):
    out = run_example(
        "sweep_gains.py", "--robots", "1", "--omegas", "40,80", "--duration", "0.4", "--out", "f.png", cwd=tmp_path
    )
    assert out.count("omega ") == 2
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_replay_a_log_replays_exactly_then_under_another_law(tmp_path):
    out = run_example("replay_a_log.py", "--duration", "0.5", "--out", "r.png", cwd=tmp_path)
    assert "largest joint difference 0.000e+00 rad" in out.splitlines()[1]  # a headless log replays exactly
    assert "largest joint difference 0.000e+00 rad" not in out.splitlines()[2]  # another law moves otherwise
    assert (tmp_path / "r.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_crtk_circle_drives_the_headless_engine_from_another_process(tmp_path):
    import re
    import signal

    from telemanip.crtk.zenoh_config import free_endpoint

    endpoint = free_endpoint()
    engine = subprocess.Popen(
        [sys.executable, "-m", "telemanip.cli", "serve", "--headless", "--api-endpoint", endpoint],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert "engine running headless" in engine.stdout.readline()
        out = run_example("crtk_circle.py", "--endpoint", endpoint, "--seconds", "4", cwd=tmp_path)
    finally:
        engine.send_signal(signal.SIGINT)
        rest, _ = engine.communicate(timeout=30)
    assert engine.returncode == 0 and "telemanip: stopped" in rest
    assert "control: free" in rest  # the example released control as it left
    assert "took control of ECM" in out
    median = float(re.search(r"distance from the circle: median ([0-9.]+) mm", out).group(1))
    # the realistic loop tracks the paper's circle to about 0.03 mm on a quiet machine; 0.5 mm is a
    # lost stream or a wrong frame, not noise
    assert median < 0.5
    assert re.search(r"streamed (\d+) servo_cp", out) and int(re.search(r"streamed (\d+)", out).group(1)) > 1000


def test_instruments_and_autocamera_move_the_tools_while_the_camera_process_follows(tmp_path):
    import re
    import signal

    from telemanip.crtk.zenoh_config import free_endpoint

    endpoint = free_endpoint()
    command = [sys.executable, "-m", "telemanip.cli"]
    engine = subprocess.Popen(
        [*command, "serve", "--headless", "--api-endpoint", endpoint], cwd=tmp_path, stdout=subprocess.PIPE, text=True
    )
    camera = None
    try:
        assert "engine running headless" in engine.stdout.readline()
        camera = subprocess.Popen(
            [*command, "camera", "auto", "--endpoint", endpoint], cwd=tmp_path, stdout=subprocess.PIPE, text=True
        )
        assert "the scope follows PSM1 and PSM2" in camera.stdout.readline()
        out = run_example("instruments_and_autocamera.py", "--endpoint", endpoint, "--seconds", "6", cwd=tmp_path)
    finally:
        if camera is not None:
            # the example's release of control ends the camera's grant (the surgeon's release always wins):
            # the camera program says so and exits; Ctrl-C if it has not
            try:
                camera_rest, _ = camera.communicate(timeout=10)
            except subprocess.TimeoutExpired:
                camera.send_signal(signal.SIGINT)
                camera_rest, _ = camera.communicate(timeout=30)
        engine.send_signal(signal.SIGINT)
        engine.communicate(timeout=30)
    assert camera.returncode == 0, camera_rest
    assert int(re.search(r"\((\d+) commands sent\)", camera_rest).group(1)) > 10  # the camera moved the scope
    worst = float(re.search(r"largest distance of the midpoint from the centre: ([0-9.]+)", out).group(1))
    assert worst < 1.0  # both tools' midpoint stayed inside the field stop all along
