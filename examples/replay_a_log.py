"""Read an MCAP session log, replay its master input headless, and plot how the replay differs.

A session log (``telemanip run --log``, or *Download session log* in the app) holds the
run's configuration, the master input and the robot's joints and tip at 50-100 Hz, as
Foxglove-readable MCAP. Replaying it drives the same master input through the pipeline
again: a headless log replays to the last bit; a replay under another law shows what that
law would have done with the surgeon's very motion. Without ``--log`` this records one first
(a 4-s master path under pd_ctc on the realistic loop, the paper's sine disturbance on) and
replays it under ``--controller``.

Run:  python examples/replay_a_log.py --out replay.png                  (about 20 s)
      python examples/replay_a_log.py --log session.mcap --controller afsmc_ctc
"""

import argparse
import math
import tempfile
from pathlib import Path

from telemanip.cli import main as telemanip
from telemanip.loop.session_log import read_session_log
from telemanip.studies.replay import replay_run


def record_a_log(folder: Path, duration: float) -> Path:
    """A master path (a slow figure of eight, 12 mm across, trocar frame) run for ``duration`` [s], logged."""
    path = folder / "master_path.csv"
    lines = ["t,x,y,z"]
    for k in range(int(round(100 * duration)) + 1):
        t = 0.01 * k
        lines.append(f"{t:.2f},{0.006 * math.sin(math.pi * t / 2):.6f},{0.004 * math.sin(math.pi * t):.6f},0.1")
    path.write_text("\n".join(lines) + "\n")
    log = folder / "session.mcap"
    status = telemanip(
        ["run", "--scenario", "path", "--path", str(path), "--duration", str(duration), "--log", str(log), "--quiet"]
    )
    if status != 0:
        raise SystemExit(f"recording the log failed with exit status {status}")
    return log


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--log", type=Path, help="an MCAP session log (one is recorded if omitted)")
    parser.add_argument("--controller", default="afsmc_ctc", help="law to replay under (default afsmc_ctc)")
    parser.add_argument("--duration", type=float, default=4.0, help="length of the recorded path [s]")
    parser.add_argument("--out", type=Path, default=Path("replay.png"), help="figure to write")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as folder:
        log = args.log or record_a_log(Path(folder), args.duration)
        logged = read_session_log(str(log))
        print(f"log: {logged.configuration['controller']}, {len(logged.times('/joint_states'))} joint samples")
        same = replay_run(str(log))  # the logged run again: a headless log replays exactly
        other = replay_run(str(log), controller=args.controller)
    print("replay as logged:    " + same.comparison().format())
    print(f"replay {args.controller}: " + other.comparison().format())

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (top, bottom) = plt.subplots(2, 1, figsize=(8, 5), sharex=True, constrained_layout=True)
    top.plot(other.t, other.logged_tip_error_mm, label=f"logged ({logged.configuration['controller']})")
    top.plot(other.t, other.replay_tip_error_mm, label=f"replayed ({args.controller})")
    top.set(ylabel="tip error [mm]", title="the same master input, two laws")
    top.legend()
    bottom.plot(other.t, 1e3 * ((other.replay_tip - other.logged_tip) ** 2).sum(axis=1) ** 0.5)
    bottom.set(xlabel="time [s]", ylabel="|tip replayed - logged| [mm]")
    figure.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
