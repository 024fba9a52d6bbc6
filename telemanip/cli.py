"""Command line: ``telemanip run`` (headless experiment) and, once the app exists, ``telemanip serve``.

Bad input gives one line on stderr that names the value, exit status 2, and no output file.
"""

import argparse
import json
import math
import os
import sys
import tempfile
from pathlib import Path

from telemanip.controllers import CONTROLLERS
from telemanip.disturbance import DEFAULT_AMPLITUDE, parse_amplitude
from telemanip.errors import TelemanipError
from telemanip.experiment import ExperimentConfig, build_simulation
from telemanip.metrics import RunMetrics


class _Parser(argparse.ArgumentParser):
    """argparse, but its errors are one line and exit 2 like ours."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise _UsageError(message)


class _UsageError(Exception):
    pass


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``telemanip`` command."""
    parser = _Parser(prog="telemanip", description="PUMA 560 endoscope telemanipulator simulator")
    commands = parser.add_subparsers(dest="command", parser_class=_Parser)
    run = commands.add_parser("run", help="run one headless experiment and print its metrics")
    run.add_argument("--controller", default="pd_ctc", help=f"control law: {', '.join(CONTROLLERS)} (default pd_ctc)")
    run.add_argument("--scenario", default="circle", help="circle | path (default circle)")
    run.add_argument("--radius", type=_float, default=0.020, help="circle radius [m] (default 0.02)")
    run.add_argument("--period", type=_float, default=4.0, help="circle period [s] (default 4)")
    run.add_argument("--depth", type=_float, default=0.100, help="insertion depth of the circle [m] (default 0.1)")
    run.add_argument("--duration", type=_float, default=8.0, help="simulated time [s] (default 8)")
    run.add_argument("--uncertainty", type=_float, default=0.2, help="mass/inertia spread of the true robot (0.2)")
    run.add_argument("--disturbance", default="sine", help="none | sine | step | noise (default sine)")
    run.add_argument(
        "--disturbance-amplitude",
        default=",".join(f"{a:g}" for a in DEFAULT_AMPLITUDE),
        help="one number or six comma-separated ones [N m] (default 5,5,2,0.5,0.5,0.2)",
    )
    run.add_argument("--disturbance-frequency", type=_float, default=1.0, help="sine frequency / noise band [Hz]")
    run.add_argument("--seed", type=_int, default=0, help="seed of perturbation, noise and disturbance (default 0)")
    run.add_argument("--path", default=None, help="CSV of t,x,y,z [s, m] in the trocar frame (scenario path)")
    run.add_argument("--no-friction", action="store_true", help="leave friction out of the plant")
    run.add_argument("--sensor-noise", action="store_true", help="encoder quantisation and sensor noise")
    run.add_argument("--payload", type=_float, default=0.0, help="unknown tip payload [kg] (default 0)")
    run.add_argument("--substeps", type=_int, default=1, help="plant sub-steps per 1 ms control period")
    run.add_argument("--integrator", default="semi_implicit_euler", help="semi_implicit_euler | rk4")
    run.add_argument("--json", dest="json_out", default=None, help="write metrics and configuration to FILE, or -")
    run.add_argument("--quiet", action="store_true", help="no table, no progress")
    return parser


def _config_from(args: argparse.Namespace) -> ExperimentConfig:
    return ExperimentConfig(
        controller=args.controller,
        scenario=args.scenario,
        radius=args.radius,
        period=args.period,
        depth=args.depth,
        duration=args.duration,
        uncertainty=args.uncertainty,
        disturbance=args.disturbance,
        disturbance_amplitude=tuple(parse_amplitude(args.disturbance_amplitude)),
        disturbance_frequency=args.disturbance_frequency,
        seed=args.seed,
        path=args.path,
        friction=not args.no_friction,
        sensor_noise=args.sensor_noise,
        payload_mass=args.payload,
        substeps=args.substeps,
        integrator=args.integrator,
    )


def format_table(metrics: RunMetrics, config: ExperimentConfig) -> str:
    """A readable summary of a run, every number with its unit."""
    joints = "".join(f"{'joint ' + str(j + 1):>11}" for j in range(6))
    lines = [
        f"controller {config.controller}, scenario {config.scenario}, {metrics.sim_time_s:g} s simulated, "
        f"uncertainty {config.uncertainty:g}, disturbance {config.disturbance}, seed {config.seed}",
        f"{'':26}{joints}",
        f"{'mean |e| [rad]':26}" + "".join(f"{v:11.6f}" for v in metrics.joint_error_mean_rad),
        f"{'max |e| [rad]':26}" + "".join(f"{v:11.6f}" for v in metrics.joint_error_max_rad),
        f"{'torque RMS [N m]':26}" + "".join(f"{v:11.3f}" for v in metrics.torque_rms_Nm),
        f"tip error          RMS {metrics.tip_error_rms_mm:8.4f} mm   max {metrics.tip_error_max_mm:8.4f} mm",
        f"RCM (trocar) error RMS {metrics.rcm_error_rms_mm:8.4f} mm   max {metrics.rcm_error_max_mm:8.4f} mm",
        f"chattering {metrics.chattering_Nm:.5f} N m/step, saturated {100 * metrics.saturated_fraction:.2f} % of steps",
        f"{metrics.steps} steps in {metrics.wall_time_s:.2f} s wall time, {metrics.real_time_factor:.1f}x real time",
    ]
    return "\n".join(lines)


def _write_json_atomically(path: Path, payload: dict) -> None:
    """Write to a temporary file beside ``path`` and rename: a failed run leaves nothing behind."""
    directory = path.resolve().parent
    if not directory.is_dir():
        raise TelemanipError(f"--json {str(path)!r}: folder {str(directory)!r} does not exist")
    handle, temporary = tempfile.mkstemp(dir=directory, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "w") as stream:
            json.dump(payload, stream, indent=2)
            stream.write("\n")
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def _finite(value: object) -> object:
    """JSON has no inf/NaN: map them to None."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, list):
        return [_finite(v) for v in value]
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    return value


def run_command(args: argparse.Namespace) -> int:
    """``telemanip run``: build, run, print, write."""
    config = _config_from(args)
    simulation = build_simulation(config)

    def progress(line: str) -> None:
        if not args.quiet:
            print(line, file=sys.stderr, flush=True)

    metrics = simulation.run(config.duration, progress=progress)
    payload = _finite({**metrics.to_dict(), "configuration": config.to_dict()})
    if not args.quiet and args.json_out != "-":
        print(format_table(metrics, config))
    if args.json_out == "-":
        if not args.quiet:
            print(format_table(metrics, config), file=sys.stderr)
        json.dump(payload, sys.stdout, indent=2)
        sys.stdout.write("\n")
    elif args.json_out:
        _write_json_atomically(Path(args.json_out), payload)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``telemanip`` console script."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help()
            return 2
        if args.command == "run":
            return run_command(args)
    except _UsageError as error:
        print(f"telemanip: error: {error}", file=sys.stderr)
        return 2
    except TelemanipError as error:
        print(f"telemanip: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("telemanip: interrupted", file=sys.stderr)
        return 130
    return 2


if __name__ == "__main__":
    sys.exit(main())
