"""``telemanip bench --teleop``: the JSON's keys and the refusals (no timed asserts: figures only exist)."""

import json

import numpy as np

from telemanip.cli import main
from telemanip.studies.step_bench import STROKE_DEPTH_M, STROKE_PERIOD_S, STROKE_SWING_M, stroke_target


def test_teleop_bench_writes_step_and_loop_figures_for_both_laws_everything_on_and_off(tmp_path, capsys):
    out = tmp_path / "teleop.json"
    command = ["bench", "--teleop", "--steps", "1000", "--seconds", "0.4", "--api-seconds", "0", "--json", str(out)]
    assert main(command) == 0
    figures = json.loads(out.read_text())
    for law in ("afsmc_ctc", "pd_ctc"):
        on = figures["teleop"][law]
        for row in (on, on["off"]):
            step = row["step_us"]
            assert 0.0 < step["median"] <= step["p99"] <= step["max"] and step["steps"] == 1000
            loop = row["realtime"]
            assert loop["seconds"] >= 0.4 and 0.0 <= loop["late_fraction"] <= 1.0
            assert loop["control_rate_hz"] > 0.0 and loop["max_lag_ms"] >= 0.0
            assert loop["lag_ms"]["p50"] <= loop["lag_ms"]["p99"] <= loop["lag_ms"]["p99.9"] <= loop["max_lag_ms"]
            floor = loop["host_floor"]  # the bare loop beside it, over the same window
            assert floor["seconds"] >= 0.4 and floor["steps"] > 0 and 0.0 <= floor["late_fraction"] <= 1.0
            tracking = step["tracking"]
            for error in (tracking["tip_error_um"], tracking["rcm_error_um"]):
                assert 0.0 < error["rms"] <= error["max"] < 5e3  # the arm follows its reference [um]
            assert row["configuration"]["fixture"] and row["configuration"]["interpolation_steps"] == 4
        assert on["configuration"]["instruments"] and on["configuration"]["camera"] == "auto"
        assert on["configuration"]["api_streaming"] and not on["off"]["configuration"]["api_streaming"]
        assert not on["off"]["configuration"]["instruments"] and on["off"]["configuration"]["camera"] == "manual"
        # the API published while the steps were timed (500 Hz: one step in two), and the listener heard it
        assert on["step_us"]["publications"] >= 400 and on["realtime"]["received_by_listener"] > 0
    assert figures["link"] == {"latency_s": 0.150, "jitter_s": 0.020, "loss": 0.01}
    printed = capsys.readouterr().out
    assert "step median" in printed and "lag p50" in printed and "p99.9" in printed and "floor" in printed


def test_teleop_bench_refuses_another_servo_loop_and_bad_seconds(capsys):
    assert main(["bench", "--teleop", "--servo", "ideal"]) == 2
    assert "realistic" in capsys.readouterr().err
    assert main(["bench", "--teleop", "--seconds", "-1"]) == 2
    assert "--seconds" in capsys.readouterr().err


def test_the_strokes_go_down_and_back_with_a_swing():
    start = np.array([0.0, 0.0, 0.10])
    t = np.linspace(0.0, STROKE_PERIOD_S, 401)
    path = np.array([stroke_target(start, s) for s in t])
    np.testing.assert_allclose(path[0], start, atol=1e-15)
    np.testing.assert_allclose(path[-1], start, atol=1e-12)  # one period: back where it began
    assert path[:, 2].max() - start[2] == STROKE_DEPTH_M
    np.testing.assert_allclose(np.abs(path[:, 1]).max(), STROKE_SWING_M, rtol=1e-4)
