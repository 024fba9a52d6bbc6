"""Old code against new: the live step with everything on (and off), alternated in one run.

The scene is ``telemanip bench --teleop``'s (fixture, 150 ms link, roll, the master's strokes); with
everything on also the two instruments moving, the camera on auto and the API streaming to a
listener in another process (one subscriber of every key). Only what both trees have is used
(``step_bench.make_session`` and ``time_steps``, ``ApiServer``), so the same scene runs on the code
before a change and after it. Each measurement is a process of its own; the rounds alternate
(old, new, new, old, ...) so that a drift of the shared machine falls on both. Printed: per side
and scene, the medians over the rounds of the step's median, p99 and CPU median [us] and of the
scope's tip and RCM errors over the timed steps (max and RMS [um]), and the new/old ratios.

    python tools/bench_live_step.py --old-tree /path/to/old/checkout [--rounds 3] [--steps 5000]

One measurement alone (the current tree, or whichever ``PYTHONPATH`` names): ``--one on|off``.
"""

import argparse
import json
import math
import os
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

NEW_TREE = Path(__file__).resolve().parents[1]


def _free_endpoint() -> str:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{probe.getsockname()[1]}"


def listen(endpoint: str) -> None:
    """The listener: subscribe to every key until stdin closes; print the samples received."""
    import zenoh

    from telemanip.crtk.zenoh_config import client_config

    received = [0]
    session = zenoh.open(client_config(endpoint))
    subscriber = session.declare_subscriber("telemanip/**", lambda sample: received.__setitem__(0, received[0] + 1))
    print("ready", flush=True)
    sys.stdin.read()
    subscriber.undeclare()
    session.close()
    print(json.dumps({"received": received[0]}), flush=True)


def measure(everything: bool, steps: int) -> dict:
    """One measurement on the importable tree: the step's figures and the scope's tracking [us], [um]."""
    try:
        from telemanip.engine.patient import default_patient
        from telemanip.server.api_server import ApiServer
        from telemanip.studies.step_bench import make_session, time_steps
    except ImportError:  # a tree from before the house issue, where all of it was telemanip.teleop
        from telemanip.teleop.api_server import ApiServer
        from telemanip.teleop.patient import default_patient
        from telemanip.teleop.step_bench import make_session, time_steps

    session = make_session("afsmc_ctc", default_patient(), everything)
    tip_errors, rcm_errors = [], []
    step = session.step
    metrics = session.simulation.metrics

    def step_and_note() -> None:
        step()
        tip_errors.append(metrics.last_tip_error)
        rcm_errors.append(metrics.last_rcm_error)

    session.step = step_and_note
    server = listener = None
    if everything:
        endpoint = _free_endpoint()
        server = ApiServer(session, endpoint)
        server.start()
        command = [sys.executable, __file__, "--listen", endpoint]
        listener = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        assert listener.stdout.readline().strip() == "ready"
        began = time.perf_counter()
        instruments = server._instruments

        def heard() -> bool:
            scope = server._listened == frozenset(server._publishers)
            return scope and (instruments is None or instruments._listened == frozenset(instruments._publishers))

        while not heard():
            session.step()
            if time.perf_counter() - began > 20.0:
                raise RuntimeError("the listener was not heard on every stream")
    try:
        figures = time_steps(session, steps)
    finally:
        if server is not None:
            server.stop()
            out, _ = listener.communicate(input="", timeout=10)
            figures["received"] = json.loads(out.strip().splitlines()[-1])["received"]
    tip, rcm = tip_errors[-steps:], rcm_errors[-steps:]
    figures["tip_error_um"] = {"max": 1e6 * max(tip), "rms": 1e6 * math.sqrt(statistics.fmean(e * e for e in tip))}
    figures["rcm_error_um"] = {"max": 1e6 * max(rcm), "rms": 1e6 * math.sqrt(statistics.fmean(e * e for e in rcm))}
    figures.pop("tracking", None)
    return figures


def _once(tree: Path, scene: str, steps: int) -> dict:
    environment = {**os.environ, "PYTHONPATH": str(tree)}
    command = [sys.executable, __file__, "--one", scene, "--steps", str(steps)]
    out = subprocess.run(command, cwd="/tmp", env=environment, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old-tree", type=Path, help="a directory whose telemanip is the old code")
    parser.add_argument("--new-tree", type=Path, default=NEW_TREE, help="the new code's (this checkout)")
    parser.add_argument("--rounds", type=int, default=3, help="old/new pairs per scene, alternated (3)")
    parser.add_argument("--steps", type=int, default=5000, help="steps timed per measurement (5000)")
    parser.add_argument("--one", choices=("on", "off"), help="one measurement on the importable tree")
    parser.add_argument("--listen", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.listen:
        listen(args.listen)
        return 0
    if args.one:
        print(json.dumps(measure(args.one == "on", args.steps)))
        return 0
    if args.old_tree is None:
        parser.error("give --old-tree (or --one on|off)")
    trees = {"old": args.old_tree.resolve(), "new": args.new_tree.resolve()}
    figures: dict = {}
    for scene in ("on", "off"):
        for round_index in range(args.rounds):
            for side in ("old", "new") if round_index % 2 == 0 else ("new", "old"):
                print(f"everything {scene}, round {round_index + 1}: {side} code ...", file=sys.stderr, flush=True)
                result = _once(trees[side], scene, args.steps)
                print(f"  {json.dumps(result)}", file=sys.stderr, flush=True)
                row = figures.setdefault((scene, side), {})
                for name in ("median", "p99", "cpu_median"):
                    row.setdefault(name, []).append(result[name])
                for name in ("tip_error_um", "rcm_error_um"):
                    for statistic in ("max", "rms"):
                        row.setdefault(f"{name[:3]} {statistic}", []).append(result[name][statistic])
    names = ("median", "p99", "cpu_median", "tip max", "tip rms", "rcm max", "rcm rms")
    print(f"{'scene':14}{'side':6}" + "".join(f"{name:>12}" for name in names))
    print(f"{'':20}" + "".join(f"{unit:>12}" for unit in ("[us]", "[us]", "[us]", "[um]", "[um]", "[um]", "[um]")))
    for scene in ("on", "off"):
        for side in ("old", "new"):
            row = figures[(scene, side)]
            cells = "".join(f"{statistics.median(row[name]):12.1f}" for name in names)
            print(f"{'everything ' + scene:14}{side:6}{cells}")
        old, new = figures[(scene, "old")], figures[(scene, "new")]
        ratios = "".join(f"{statistics.median(new[n]) / statistics.median(old[n]):12.2f}" for n in names[:3])
        print(f"{'':14}{'new/old':6}{ratios}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
