"""Old code against new: headless runs must be bit-identical across a change that should not change behaviour.

Each command runs once on each tree (``python -m telemanip.cli`` with the tree first on ``PYTHONPATH``)
and writes its JSON; every number is then compared exactly, the wall-clock figures and the paths of
the files named on the command line aside. A refactoring passes when every line says ``identical``.

    python tools/headless_identity.py --old-tree /path/to/old/checkout
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

NEW_TREE = Path(__file__).resolve().parents[1]

#: The headless commands compared (``OUT`` is the JSON file each writes): five laws, both servo loops,
#: a disturbance, sensor noise, a path through the master link, the camera task and the instruments' task.
COMMANDS = (
    "run --duration 2 --json OUT --quiet",
    "run --controller pd_ctc --duration 2 --json OUT --quiet",
    "run --controller smc_ctc --disturbance step --sensor-noise --duration 1.5 --json OUT --quiet",
    "run --controller fuzzy_smc_ctc --servo ideal --duration 1.5 --json OUT --quiet",
    "run --controller slotine_li --scenario path --path camera_task --duration 3 --latency-ms 50 --jitter-ms 5 "
    "--loss 0.01 --json OUT --quiet",
    "task --json OUT --quiet",
    "task --instruments bimanual_1 --json OUT --quiet",
)

#: Keys whose values differ from run to run or from tree to tree by what they are, not by what was computed.
NOT_COMPARED = frozenset({"wall_time_s", "real_time_factor", "configuration"})


def _numbers(value):
    """``value`` without the keys that are not compared."""
    if isinstance(value, dict):
        return {k: _numbers(v) for k, v in value.items() if k not in NOT_COMPARED}
    if isinstance(value, list):
        return [_numbers(v) for v in value]
    return value


def run(tree: Path, command: str, out: Path) -> dict:
    """The JSON ``command`` writes on ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    argv = [sys.executable, "-m", "telemanip.cli", *command.replace("OUT", str(out)).split()]
    done = subprocess.run(argv, env=env, cwd=out.parent, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{tree}: telemanip {command} failed: {done.stderr.strip().splitlines()[-1:]}")
    return json.loads(out.read_text())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old-tree", required=True, type=Path, help="a checkout of the code before the change")
    args = parser.parse_args()
    different = 0
    with tempfile.TemporaryDirectory() as folder:
        for k, command in enumerate(COMMANDS):
            old = run(args.old_tree.resolve(), command, Path(folder) / f"old-{k}.json")
            new = run(NEW_TREE, command, Path(folder) / f"new-{k}.json")
            same = _numbers(old) == _numbers(new)
            different += not same
            print(f"{'identical' if same else 'DIFFERENT'}  telemanip {command.replace(' --json OUT', '')}", flush=True)
    print(f"{len(COMMANDS) - different} of {len(COMMANDS)} commands identical to the last bit")
    sys.exit(1 if different else 0)


if __name__ == "__main__":
    main()
