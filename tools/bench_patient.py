"""Figures for the inside-the-patient features, printed with their units (medians of repeats).

* anatomy build time (meshes from the seed);
* distance grid: build time from the meshes and load time from the cache;
* fixture cost per query: a target in the free space, and one the fixture moves;
* the 1 kHz teleoperation step (afsmc_ctc, live reference, master strokes) without and with
  the fixture, the master link (150 ms, 20 ms jitter, 1 % loss) and a scope roll
  (:mod:`telemanip.studies.step_bench`, as ``telemanip bench --teleop``);
* MCAP session log size per minute of simulated time at the default 100 Hz;
* the real-time 1 kHz loop (the engine's situation, no viewer) for 20 s with the fixture,
  the link and a roll on: late steps.

Run: ``python tools/bench_patient.py [--build-grid]`` (one to two minutes on two cores;
``--build-grid`` adds the grid's build from the meshes, 7-35 s).
"""

import statistics
import sys
import time

import numpy as np

from telemanip.engine.fixture import VirtualFixture
from telemanip.engine.patient import default_patient
from telemanip.engine.session import TeleopSession
from telemanip.loop.session_log import SessionRecorder
from telemanip.model.anatomy import build_anatomy
from telemanip.model.distance_grid import DistanceGrid, default_grid
from telemanip.studies.experiment import ExperimentConfig, build_simulation
from telemanip.studies.step_bench import make_session, run_realtime, time_steps


def median_time(function, repeats: int) -> float:
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        samples.append(time.perf_counter() - start)
    return statistics.median(samples)


def main() -> None:
    build = median_time(lambda: build_anatomy(0), 7)
    print(f"anatomy build (seed 0, 8 closed meshes): {1e3 * build:.1f} ms median of 7")
    if "--build-grid" in sys.argv:
        grid = DistanceGrid.build(build_anatomy(0))
        print(f"distance grid build ({grid.shape} samples, 2 mm): {grid.build_seconds:.1f} s (one run)")
    print(f"distance grid load from assets/anatomy: {1e3 * median_time(default_grid, 5):.0f} ms median of 5")

    fixture = VirtualFixture(default_grid())
    rng = np.random.default_rng(0)
    points = rng.uniform(fixture.grid.origin, fixture.grid.upper, (20000, 3))
    distance = fixture.grid.sample_many(points)
    free = points[distance > 0.01][:2000]
    acting = points[(distance < 0.004) & (distance > -0.01)][:2000]
    for name, batch in (("free target", free), ("target moved", acting)):
        per_query = [median_time(lambda b=batch: [fixture.project(p) for p in b], 1) / len(batch) for _ in range(5)]
        print(f"fixture query, {name}: {1e6 * statistics.median(per_query):.1f} us median of 5 x {len(batch)}")

    # the teleoperation step and the real-time loop are the library's (telemanip bench --teleop)
    patient = default_patient()
    plain = time_steps(TeleopSession(controller="afsmc_ctc"), 5000)
    full = time_steps(make_session("afsmc_ctc", patient), 5000)
    print(
        f"teleoperation step, afsmc_ctc, master strokes: {plain['median']:.0f} us plain, {full['median']:.0f} us "
        f"with fixture + link + roll (medians; p99 {plain['p99']:.0f} and {full['p99']:.0f} us)"
    )

    config = ExperimentConfig(duration=10.0, controller="afsmc_ctc")
    simulation = build_simulation(config)
    recorder = SessionRecorder(simulation, rate_hz=100.0, configuration=config.to_dict()).attach()
    simulation.run(config.duration)
    size = len(recorder.to_bytes())
    print(f"MCAP session log at 100 Hz: {size / 1e6 * 60.0 / config.duration:.2f} MB per minute (zstd chunks)")

    session = make_session("afsmc_ctc", patient)
    loop = run_realtime(session, 20.0)
    lag = loop["lag_ms"]
    print(
        f"real-time loop, 20 s, afsmc_ctc with fixture + link + roll: {loop['steps']} steps, late "
        f"{100 * loop['late_fraction']:.2f} %, rate {loop['control_rate_hz']:.0f} Hz, lag p50/p99/p99.9 "
        f"{lag['p50']:.2f}/{lag['p99']:.2f}/{lag['p99.9']:.2f} ms, max lag {loop['max_lag_ms']:.1f} ms, "
        f"fixture hits {session.teleop_reference.fixture_hits}"
    )


if __name__ == "__main__":
    main()
