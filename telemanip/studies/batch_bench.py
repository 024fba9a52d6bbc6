"""Microseconds per trial-step of the batched loop, beside the single step, measured in one run.

A trial-step is one 1 ms control period of one trial: measurement, reference, law,
plant (``abaInParallel`` with friction, stops, saturation, disturbance) and the
metrics' share (tip and RCM by the vectorised kinematics, once per chunk). Every
trial of the batch runs the default experiment (the paper's circle, 20 % uncertainty,
friction, sine disturbance, ideal sensors) on the same true robot, with its own state.
The single figure is ``telemanip bench``'s step (:func:`telemanip.studies.bench.time_law`).

    python -m telemanip.studies.batch_bench [--laws pd_ctc,afsmc_ctc] [--sizes 1,16,64,256] [--profile]

pinocchio gets one thread; ``--one-core`` also pins the process to one CPU.
"""

import argparse
import cProfile
import io
import json
import os
import pstats
import statistics
import sys
import time
from collections.abc import Callable, Sequence

from telemanip.studies.batch_experiment import build_batch_simulation, reference_key
from telemanip.studies.bench import time_law
from telemanip.studies.experiment import ExperimentConfig, build_simulation

SIZES = (1, 16, 64, 256)
LAWS = ("pd_ctc", "afsmc_ctc")


def time_batched(law: str, size: int, steps: int, repeats: int, references: dict) -> dict:
    """Median, min and max microseconds per trial-step of a batch of ``size`` default runs of ``law``."""
    duration = (repeats + 1) * steps * 1e-3 + 0.5
    simulation = build_batch_simulation([ExperimentConfig(controller=law, duration=duration)] * size, references)
    simulation.reference.prepare(int(round(duration / simulation.dt)) + 1)
    step = simulation.step
    for _ in range(min(100, steps)):  # warm up
        step()
    per_trial_step = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(steps):
            step()
        per_trial_step.append((time.perf_counter() - start) / (steps * size) * 1e6)
    return {
        "us_per_trial_step": statistics.median(per_trial_step),
        "min_us": min(per_trial_step),
        "max_us": max(per_trial_step),
        "steps": steps,
        "repeats": repeats,
    }


def profile_batched(law: str, size: int, steps: int = 1000, top: int = 16) -> str:
    """Where a batched step spends its time: cProfile's table, sorted by own time."""
    duration = steps * 1e-3 + 0.5
    simulation = build_batch_simulation([ExperimentConfig(controller=law, duration=duration)] * size)
    simulation.reference.prepare(steps + 2)
    profiler = cProfile.Profile()
    profiler.enable()
    for _ in range(steps):
        simulation.step()
    profiler.disable()
    out = io.StringIO()
    pstats.Stats(profiler, stream=out).sort_stats("tottime").print_stats(top)
    return out.getvalue()


def run_batch_bench(
    laws: Sequence[str] = LAWS,
    sizes: Sequence[int] = SIZES,
    single_steps: int = 2000,
    repeats: int = 5,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """The single step and the batched trial-step of every law and size, in one run.

    Returns:
        ``{"single": {law: {"us_per_step": ...}}, "batched": {law: {N: {"us_per_trial_step": ...}}}}``.
    """
    say = progress or (lambda line: None)
    references: dict = {}
    reference = build_simulation(ExperimentConfig()).reference
    reference.prepare((repeats + 2) * single_steps + 1000)
    references[reference_key(ExperimentConfig())] = reference
    result: dict = {"single": {}, "batched": {}}
    for law in laws:
        single = time_law(law, single_steps, repeats, reference)
        result["single"][law] = {"us_per_step": single.median_us, "min_us": single.min_us, "max_us": single.max_us}
        say(f"{law:12} single            {single.median_us:8.2f} us/step")
        result["batched"][law] = {}
        for size in sizes:
            steps = max(200, 40000 // size)  # about the same work per size
            timing = time_batched(law, size, steps, repeats, references)
            result["batched"][law][size] = timing
            say(f"{law:12} batched N = {size:<5d} {timing['us_per_trial_step']:8.2f} us/trial-step")
    return result


def format_batch_bench(result: dict) -> str:
    """The table: per law, the single step and the batched trial-step per N, and their ratio."""
    sizes = sorted({size for law in result["batched"].values() for size in law})
    header = f"{'law':12}{'single':>10}" + "".join(f"{'N=' + str(n):>10}" for n in sizes) + f"{'speed-up':>10}"
    units = f"{'':12}{'[us/step]':>10}" + "".join(f"{'[us/t-s]':>10}" for _ in sizes) + f"{'[x]':>10}"
    lines = [header, units]
    for law, single in result["single"].items():
        batched = result["batched"][law]
        best = min(batched[n]["us_per_trial_step"] for n in sizes)
        lines.append(
            f"{law:12}{single['us_per_step']:10.2f}"
            + "".join(f"{batched[n]['us_per_trial_step']:10.2f}" for n in sizes)
            + f"{single['us_per_step'] / best:10.1f}"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m telemanip.studies.batch_bench", description=__doc__.split("\n")[0])
    parser.add_argument("--laws", default=",".join(LAWS), help="comma-separated laws (pd_ctc,afsmc_ctc)")
    parser.add_argument("--sizes", default=",".join(map(str, SIZES)), help="comma-separated batch sizes (1,16,64,256)")
    parser.add_argument("--repeats", type=int, default=5, help="timed repeats, the median is reported (5)")
    parser.add_argument("--one-core", action="store_true", help="pin the process to one CPU")
    parser.add_argument("--profile", action="store_true", help="print cProfile of each law at N = 64 instead")
    parser.add_argument("--json", metavar="FILE", help="also write the figures as JSON ('-' for stdout)")
    args = parser.parse_args(argv)
    try:
        sizes = [int(s) for s in args.sizes.split(",")]
    except ValueError:
        print(f"telemanip: --sizes {args.sizes!r} must be comma-separated integers", file=sys.stderr)
        return 2
    if any(s < 1 for s in sizes) or args.repeats < 1:
        print(f"telemanip: batch sizes {sizes} and --repeats {args.repeats} must be >= 1", file=sys.stderr)
        return 2
    laws = args.laws.split(",")
    if args.one_core and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    if args.profile:
        for law in laws:
            print(f"--- {law}, N = 64 ---")
            print(profile_batched(law, 64))
        return 0
    result = run_batch_bench(laws, sizes, repeats=args.repeats, progress=lambda line: print(line, file=sys.stderr))
    print(format_batch_bench(result))
    if args.json:
        text = json.dumps(result, indent=2)
        if args.json == "-":
            print(text)
        else:
            with open(args.json, "w") as stream:
                stream.write(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
