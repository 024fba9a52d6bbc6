"""The host's floor: the engine's own pacing around a step that does nothing, in a process of its own."""

import time

from telemanip.studies.host_floor import HostFloor, floor_line


def test_the_host_floor_runs_a_bare_loop_over_the_window_and_reports_its_late_steps_and_lags():
    with HostFloor(dt=1e-3) as floor:
        time.sleep(1.0)
    result = floor.result
    assert result["seconds"] >= 1.0
    # liveness, not speed: a bare 1 kHz loop makes about 1000 steps a second; a tenth of that is a broken host
    assert result["steps"] >= 100 * result["seconds"]
    assert 0.0 <= result["late_fraction"] <= 1.0
    lag = result["lag_ms"]
    assert 0.0 <= lag["p50"] <= lag["p99"] <= lag["p99.9"]
    assert "SCHED_FIFO" in result["priority"] or "normal priority" in result["priority"]  # says what it got
    line = floor_line(result)
    assert f"{100 * result['late_fraction']:.2f} % late" in line and f"over {result['seconds']:.1f} s" in line
    assert floor_line(None) == "host floor: not measured"
