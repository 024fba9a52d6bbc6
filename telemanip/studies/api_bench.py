"""``telemanip bench --teleop``'s API figures: the headless engine with programs streaming to it.

Two phases of ``seconds`` each on one headless engine (the session ``telemanip serve --headless``
runs, prepared as its process is: real-time priority where granted, the GIL's switch interval):

* *in process*: a thread of this process streams the same circle straight into the arm's
  ``servo_cp`` (:class:`~telemanip.engine.program_arm.ProgramArm`) at 1 kHz, the API not started;
* *API*: the API started, and another process (:mod:`telemanip.crtk.bench_clients`) streams
  ``servo_cp`` at 1 kHz while two more clients read every ``measured_cp``.

For each: the real-time loop's late fraction, rate, resyncs and lag, and each live step's wall
time as the loop ran it (median, p99); for the API phase also the time from a ``servo_cp``'s send
to the arrival of the first ``setpoint_cp`` that used it (loopback).
"""

import json
import statistics
import subprocess
import sys
import time
from collections.abc import Callable

import numpy as np

from telemanip.crtk.zenoh_config import free_endpoint
from telemanip.errors import TelemanipError
from telemanip.server.api_server import ApiServer
from telemanip.server.engine_process import EngineSettings, build_session, prepare_engine_process
from telemanip.studies.step_bench import _percentile


def _loop_figures(session, before, steps: list[float], wall: float) -> dict:
    stats = session.runner.stats()
    count = stats.steps - before.steps
    timed = sorted(1e6 * step for step in steps)
    return {
        "seconds": wall,
        "steps": count,
        "late_fraction": (stats.late_steps - before.late_steps) / max(1, count),
        "control_rate_hz": count / wall,
        "resyncs": stats.resyncs - before.resyncs,
        "max_lag_ms": stats.max_lag_ms,
        "step_us": {"median": statistics.median(timed), "p99": _percentile(timed, 0.99)} if timed else None,
    }


def _stream_in_process(session, seconds: float) -> None:
    """The bench client's circle, into the arm directly from a thread of this process, at 1 kHz."""
    from telemanip.crtk.bench_clients import CIRCLE_PERIOD_S, CIRCLE_RADIUS_M, SERVO_RATE_HZ

    start = session.teleop_reference.target
    centre = start - [CIRCLE_RADIUS_M, 0.0, 0.0]
    began = next_send = time.perf_counter()
    while (now := time.perf_counter()) - began < seconds:
        angle = 2.0 * np.pi * (now - began) / CIRCLE_PERIOD_S
        session.program.servo_cp(centre + [CIRCLE_RADIUS_M * np.cos(angle), CIRCLE_RADIUS_M * np.sin(angle), 0.0])
        next_send += 1.0 / SERVO_RATE_HZ
        time.sleep(max(0.0, next_send - time.perf_counter()))


def run_api_bench(law: str, seconds: float, progress: Callable[[str], None] | None = None) -> dict:
    """Both phases for ``law``.

    Returns:
        ``{"law", "endpoint", "in_process": {...}, "streaming": {...}, "clients": {...}, "latency_ms": {...}}``:
        each phase's ``seconds``, ``steps``, ``late_fraction``, ``control_rate_hz``, ``resyncs``,
        ``max_lag_ms`` and ``step_us`` ({median, p99} [us]); the clients' figures; the
        servo_cp-to-setpoint_cp latency ({p50, p99, max} [ms]).
    """
    say = progress or (lambda line: None)
    switch_interval = sys.getswitchinterval()
    endpoint = free_endpoint()
    session = build_session(EngineSettings(controller=law))
    api = ApiServer(session, endpoint)
    prepare_engine_process(session)
    session.start()
    result: dict = {"law": law, "endpoint": endpoint}
    try:
        time.sleep(0.5)
        session.take_control("API client bench in process", "api")
        before, steps, began = session.runner.stats(), session.runner.record_steps(), time.perf_counter()
        _stream_in_process(session, seconds)
        session.runner.stop_recording_steps()
        result["in_process"] = _loop_figures(session, before, steps, time.perf_counter() - began)
        session.release_control(session.control.holder.lease)
        say(_line(f"{law} in process", result["in_process"]))
        api.start()
        time.sleep(0.3)
        clients = subprocess.Popen(
            [sys.executable, "-m", "telemanip.crtk.bench_clients", "--endpoint", endpoint, "--seconds", f"{seconds:g}"],
            stdout=subprocess.PIPE,
            text=True,
        )
        while session.control.holder is None and clients.poll() is None:
            time.sleep(0.001)  # timing starts when the streamer holds control
        before, steps, began = session.runner.stats(), session.runner.record_steps(), time.perf_counter()
        output, _ = clients.communicate(timeout=seconds + 60)
        session.runner.stop_recording_steps()
        result["streaming"] = _loop_figures(session, before, steps, time.perf_counter() - began)
        if clients.returncode != 0:
            raise TelemanipError(f"the API bench's clients failed (exit status {clients.returncode})")
        result["clients"] = json.loads(output.strip().splitlines()[-1])
        result["latency_ms"] = result["clients"]["latency_ms"]
        result["streaming"]["published"] = api.published
        say(
            _line(f"{law} API", result["streaming"])
            + f", servo_cp -> setpoint_cp p99 {result['clients']['latency_ms']['p99']:.2f} ms"
        )
    finally:
        api.stop()
        session.stop()
        sys.setswitchinterval(switch_interval)
    return result


def _line(what: str, figures: dict) -> str:
    step = figures["step_us"] or {"median": float("nan"), "p99": float("nan")}
    return (
        f"{what:24} step {step['median']:6.1f} us median, p99 {step['p99']:6.1f}; "
        f"{100 * figures['late_fraction']:.2f} % late, {figures['control_rate_hz']:.0f} Hz, "
        f"{figures['resyncs']} resyncs"
    )


def format_api_bench(result: dict) -> str:
    """The lines ``telemanip bench --teleop`` prints for the API."""
    lines = [f"API, headless engine, {result['law']}: a client streaming servo_cp at 1 kHz, two reading measured_cp"]
    for name, label in (("in_process", "same circle, in process"), ("streaming", "over the API")):
        lines.append("  " + _line(label, result[name]))
    latency = result["latency_ms"]
    lines.append(
        f"  servo_cp -> setpoint_cp: p50 {latency['p50']:.2f} ms, p99 {latency['p99']:.2f} ms, "
        f"max {latency['max']:.2f} ms ({result['clients']['setpoints_matched']} setpoints, loopback)"
    )
    return "\n".join(lines)


if __name__ == "__main__":  # python -m telemanip.studies.api_bench [seconds]
    print(json.dumps(run_api_bench("afsmc_ctc", float(sys.argv[1]) if len(sys.argv) > 1 else 10.0, print), indent=1))
