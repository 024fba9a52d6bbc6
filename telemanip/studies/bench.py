"""``telemanip bench``: microseconds per 1 ms control step for every law, against Robotics Toolbox.

A step is what the real-time loop runs: read the encoders and estimate the velocity,
reference lookup, the law, the servo loop (delay, saturation, current loop) and the
plant (pin.aba with friction, stops and disturbance, 4 sub-steps in the realistic
loop), and the metrics (tip and RCM through forward kinematics). The joint reference is solved before timing.

The outside reference is the same closed loop written with Robotics Toolbox for
Python's ``Puma560``: ``rne`` for a PD computed-torque law, ``accel`` for the plant,
semi-implicit Euler, on the same joint reference (``pip install 'telemanip[bench]'``).
"""

import cProfile
import io
import pstats
import statistics
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from telemanip.controllers import CONTROLLERS
from telemanip.sim.reference import TrajectoryReference
from telemanip.sim.servo import ServoConfig
from telemanip.studies.experiment import ExperimentConfig, build_simulation


@dataclass(frozen=True)
class StepTiming:
    """Cost of one control step.

    Attributes:
        name: law name, or ``roboticstoolbox`` for the outside reference.
        median_us: median over the repeats of the mean step time [us].
        min_us: fastest repeat [us].
        max_us: slowest repeat [us].
        real_time_factor: control period over the median step time.
        repeats: timed repeats.
        steps: steps per repeat.
    """

    name: str
    median_us: float
    min_us: float
    max_us: float
    real_time_factor: float
    repeats: int
    steps: int


def _time(run_steps: Callable[[int], None], steps: int, repeats: int, name: str, dt: float) -> StepTiming:
    run_steps(min(200, steps))  # warm up caches and branch predictors
    per_step = []
    for _ in range(repeats):
        start = time.perf_counter()
        run_steps(steps)
        per_step.append((time.perf_counter() - start) / steps * 1e6)
    median = statistics.median(per_step)
    return StepTiming(name, median, min(per_step), max(per_step), dt * 1e6 / median, repeats, steps)


def time_law(
    name: str,
    steps: int = 2000,
    repeats: int = 7,
    reference: TrajectoryReference | None = None,
    servo: ServoConfig | None = None,
) -> StepTiming:
    """Time ``name`` on the default experiment (circle, 20 % uncertainty, friction, sine disturbance)."""
    config = ExperimentConfig(
        controller=name, duration=(repeats + 1) * steps * 1e-3 + 1.0, servo=servo or ServoConfig()
    )
    simulation = build_simulation(config, reference)
    simulation.reference.prepare(int(config.duration / config.dt) + 2)

    def run_steps(n: int) -> None:
        step = simulation.step
        for _ in range(n):
            step()

    return _time(run_steps, steps, repeats, name, config.dt)


def time_roboticstoolbox(reference: TrajectoryReference, steps: int = 2000, repeats: int = 7) -> StepTiming:
    """The same closed loop on Robotics Toolbox's Puma560: rne for the law, accel for the plant."""
    import roboticstoolbox as rtb

    robot = rtb.models.DH.Puma560()
    dt, kp, kv = 1e-3, 22500.0, 375.0
    samples = [reference.at(k) for k in range(steps + 1)]
    state = {"q": samples[0].q.copy(), "qd": np.zeros(6), "k": 0}

    def run_steps(n: int) -> None:
        q, qd = state["q"], state["qd"]
        for _ in range(n):
            r = samples[state["k"] % steps]
            qdd_command = r.qdd + kv * (r.qd - qd) + kp * (r.q - q)
            tau = robot.rne(q, qd, qdd_command)
            qdd = robot.accel(q, qd, tau)
            qd = qd + dt * qdd
            q = q + dt * qd
            state["k"] += 1
        state["q"], state["qd"] = q, qd

    return _time(run_steps, steps, repeats, "roboticstoolbox", dt)


def profile_law(name: str, steps: int = 3000, top: int = 14, servo: ServoConfig | None = None) -> str:
    """Where one law's step spends its time: cProfile's table, sorted by own time."""
    config = ExperimentConfig(controller=name, duration=steps * 1e-3 + 1.0, servo=servo or ServoConfig())
    simulation = build_simulation(config)
    simulation.reference.prepare(steps + 2)
    profiler = cProfile.Profile()
    profiler.enable()
    for _ in range(steps):
        simulation.step()
    profiler.disable()
    out = io.StringIO()
    pstats.Stats(profiler, stream=out).sort_stats("tottime").print_stats(top)
    return out.getvalue()


def run_bench(
    laws: tuple[str, ...] = tuple(CONTROLLERS),
    steps: int = 2000,
    repeats: int = 7,
    progress: Callable[[str], None] | None = None,
    servo: ServoConfig | None = None,
) -> dict:
    """Time every law (on the servo loop ``servo``, the realistic one by default) and the Robotics
    Toolbox loop (ideal: no estimator, no delay, one plant step) in one run; ratios are to the toolbox loop."""
    say = progress or (lambda line: None)
    servo = servo or ServoConfig()
    config = ExperimentConfig(servo=servo)
    reference = build_simulation(config).reference
    reference.prepare((repeats + 2) * steps + 1000)
    timings = []
    for name in laws:
        timings.append(time_law(name, steps, repeats, reference, servo))
        say(f"{name:16} {timings[-1].median_us:7.1f} us/step")
    try:
        outside = time_roboticstoolbox(reference, steps, repeats)
        say(f"{'roboticstoolbox':16} {outside.median_us:7.1f} us/step")
    except ImportError:
        outside = None
        say("roboticstoolbox-python is not installed (pip install 'telemanip[bench]'): no outside reference")
    rows = []
    for timing in timings:
        row = asdict(timing)
        row["speedup_vs_roboticstoolbox"] = outside.median_us / timing.median_us if outside else None
        rows.append(row)
    single = {row["name"]: {**row, "us_per_step": row["median_us"]} for row in rows}  # the key --json readers use
    return {
        "laws": rows,
        "single": single,
        "roboticstoolbox": asdict(outside) if outside else None,
        "servo": servo.to_dict(),
    }


def format_bench(result: dict) -> str:
    """The table ``telemanip bench`` prints."""
    lines = [
        f"{'law':16}{'median':>10}{'min':>10}{'max':>10}{'real time':>11}{'vs RTB':>9}",
        f"{'':16}{'[us/step]':>10}{'[us/step]':>10}{'[us/step]':>10}{'[x]':>11}{'[x]':>9}",
    ]
    for row in result["laws"]:
        ratio = row["speedup_vs_roboticstoolbox"]
        lines.append(
            f"{row['name']:16}{row['median_us']:10.1f}{row['min_us']:10.1f}{row['max_us']:10.1f}"
            f"{row['real_time_factor']:11.1f}{ratio if ratio is not None else float('nan'):9.2f}"
        )
    outside = result["roboticstoolbox"]
    if outside:
        lines.append(
            f"{'roboticstoolbox':16}{outside['median_us']:10.1f}{outside['min_us']:10.1f}{outside['max_us']:10.1f}"
            f"{outside['real_time_factor']:11.1f}{1.0:9.2f}"
        )
    return "\n".join(lines)
