"""Command line: ``telemanip serve`` (the browser app), ``telemanip run`` (one headless experiment),
``telemanip gains`` (what each law accepts) and ``telemanip compare`` (the paper's comparison).

Bad input gives one line on stderr that names the value, exit status 2, and no output file.
"""

import argparse
import difflib
import json
import math
import os
import sys
import tempfile
from importlib import metadata
from pathlib import Path

from telemanip.controllers import CONTROLLERS, DEFAULT_CONTROLLER
from telemanip.controllers.estimators import ESTIMATORS
from telemanip.crtk.keys import DEFAULT_ENDPOINT
from telemanip.errors import TelemanipError
from telemanip.model.asset_files import ASSET_ROOT
from telemanip.sim.disturbance import DEFAULT_AMPLITUDE, KINDS, parse_amplitude
from telemanip.sim.metrics import RunMetrics
from telemanip.sim.plant import INTEGRATORS
from telemanip.sim.servo import PROFILE_DEFAULTS, PROFILES, ServoConfig
from telemanip.studies.experiment import SCENARIOS, ExperimentConfig, build_simulation

#: The master path ``telemanip task`` runs without ``--path``: a shipped one (``assets/paths/``),
#: the scripted visit of the camera task's five targets (:mod:`telemanip.teleop.task_path`).
DEFAULT_TASK_PATH = "camera_task"


class _Parser(argparse.ArgumentParser):
    """argparse, but its errors are one line and exit 2 like ours."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise _UsageError(message)


class _UsageError(Exception):
    pass


def _nearest(value: str, known) -> str | None:
    """The known name closest to ``value`` (difflib's ratio, case ignored: kp is a typo of Kp), or None."""
    lowered = {name.lower(): name for name in known}
    close = difflib.get_close_matches(str(value).lower(), list(lowered), n=1)
    return lowered[close[0]] if close else None


def _choice(value: str, known, what: str) -> str:
    """``value`` if it is one of ``known``; else a usage error naming it, the nearest known name and them all.

    Args:
        value: the name given.
        known: the names accepted.
        what: what the name is, for the message (``controller``, ``pd_ctc gain``).
    """
    known = list(known)
    if value in known:
        return value
    nearest = _nearest(value, known)
    hint = f"; did you mean {nearest!r}?" if nearest else ";"
    raise _UsageError(f"unknown {what} {value!r}{hint} known: {', '.join(known)}")


#: Shipped instrument paths' names begin so (``assets/paths/bimanual_1.csv``); the others are scope paths.
INSTRUMENT_PATH_PREFIX = "bimanual_"


def shipped_paths(instruments: bool = False) -> dict[str, Path]:
    """The scope's master paths that ship with telemanip (``assets/paths/*.csv``), or its instrument paths, by name."""
    paths = sorted((ASSET_ROOT / "paths").glob("*.csv"))
    return {path.stem: path for path in paths if path.stem.startswith(INSTRUMENT_PATH_PREFIX) == instruments}


def path_argument(text: str, option: str = "--path") -> str:
    """A path option's value: a CSV file, or else the name of a shipped path (``camera_task``, ``camera_task.csv``).

    A file of that name in the working folder wins. A name that is neither is left for the CSV
    reader to refuse, unless it is close to a shipped path's name.

    Args:
        text: the value given.
        option: ``--path`` (the scope's paths) or ``--instruments`` (the instruments' paths).
    """
    if Path(text).exists():
        return text
    shipped = shipped_paths(instruments=option == "--instruments")
    name = text[:-4] if text.endswith(".csv") else text
    if name in shipped:
        return str(shipped[name])
    nearest = _nearest(name, shipped) if Path(text).name == text else None
    if nearest is not None:
        raise _UsageError(
            f"{option} {text!r} is neither a file nor a shipped path; did you mean {nearest!r}? "
            f"shipped: {', '.join(shipped)}"
        )
    return text


def _float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None


def _seed(text: str) -> int:
    value = _int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be a non-negative integer (numpy seeds cannot be negative)")
    return value


def _add_servo_arguments(parser: argparse.ArgumentParser) -> None:
    """The servo-loop options every simulating command shares."""
    parser.add_argument(
        "--servo", default="realistic", help=f"servo loop between law and plant: {' | '.join(PROFILES)} (realistic)"
    )
    parser.add_argument("--delay-steps", type=_int, default=None, help="torque delay [samples] (realistic: 1)")
    parser.add_argument(
        "--current-loop-ms", type=_float, default=None, help="current-loop time constant [ms] (realistic: 0.5)"
    )
    parser.add_argument(
        "--velocity-estimator",
        default=None,
        help=f"none (true velocity) | {' | '.join(ESTIMATORS)} (realistic: the law's default)",
    )
    parser.add_argument(
        "--estimator-param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a parameter of the velocity estimator (repeatable)",
    )


def servo_from(args: argparse.Namespace, substeps: int | None = None, law: str | None = None) -> ServoConfig:
    """The :class:`ServoConfig` of the servo options (validated: bad values raise ConfigurationError).

    Args:
        args: the parsed options.
        substeps: plant sub-steps per control period (the profile's if None).
        law: the law the loop serves, if one: its default estimator's parameter names are then checked.
    """
    profile = _choice(args.servo, PROFILES, "servo profile")
    estimator = args.velocity_estimator
    if estimator is not None:
        _choice(estimator, ("none", *ESTIMATORS), "velocity estimator")
    elif PROFILE_DEFAULTS[profile]["velocity_estimator"] is None and law is not None:
        estimator = CONTROLLERS[law].default_estimator  # what the loop will run
    params = []
    for item in args.estimator_param:
        name, sep, text = item.partition("=")
        try:
            value = float(text)
        except ValueError:
            value = None
        if not sep or not name.strip() or value is None:
            raise _UsageError(f"--estimator-param {item!r} must read NAME=NUMBER")
        if estimator in ESTIMATORS:
            _choice(name.strip(), [p.name for p in ESTIMATORS[estimator].params_spec], f"{estimator} parameter")
        params.append((name.strip(), value))
    tau = None if args.current_loop_ms is None else args.current_loop_ms * 1e-3
    if tau is not None and not math.isfinite(tau):
        raise _UsageError(f"--current-loop-ms {args.current_loop_ms!r} must be a finite number")
    return ServoConfig(
        profile=args.servo,
        delay_steps=args.delay_steps,
        current_loop_tau=tau,
        substeps=substeps,
        velocity_estimator=args.velocity_estimator,
        estimator_params=tuple(params),
    )


def _installed_version() -> str:
    """The version of the installed distribution (pyproject.toml's), or 'unknown' when run uninstalled."""
    try:
        return metadata.version("telemanip")
    except metadata.PackageNotFoundError:
        return "unknown (not installed)"


#: What ``telemanip replay --help`` says about the logs it takes and what its comparison means.
REPLAY_DESCRIPTION = """\
Run a session log again, headless, and compare the replay with the log at every logged instant
(joint angles [rad], tip [mm], trocar frame).

telemanip run --log FILE.mcap: replayed from the logged configuration (the circle) or the
  attached master path. A headless run is deterministic: tolerance 0, the replay must equal the
  log to the last bit.

The app's Download session log: replayed from the logged joint reference, the output of the live
  pipeline (link, virtual fixture, tremor filter and speed limit, limits, scope roll, holds,
  scenarios), every 10 ms, through the session's law, servo loop and plant; the logged law and
  gain changes, resets, scenario starts and adaptation resets are redone where the log puts them.
  Tolerance at each instant: the logged plus the replayed tip error there. The replay's reference
  is the session's at the logged instants, so the two arms, tracking the same desired tip, can
  differ by no more; between the instants it is a spline through them, and the encoder's counts
  and the friction make a path of their own out of that (0.07-0.14 mm of tip at most on
  generated sessions on the realistic loop, 0.004 mm on the ideal loop).
  Not reproduced, and named in the report: plant changes (the log holds the first plant only).
  Not in the log: events older than the app's last 500, and plant changes and adaptation resets
  in logs written before those were logged.
"""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``telemanip`` command."""
    parser = _Parser(prog="telemanip", description="PUMA 560 endoscope telemanipulator simulator")
    parser.add_argument("--version", action="version", version=f"telemanip {_installed_version()}")
    commands = parser.add_subparsers(dest="command", parser_class=_Parser)
    run = commands.add_parser("run", help="run one headless experiment and print its metrics")
    run.add_argument(
        "--controller",
        default=DEFAULT_CONTROLLER,
        help=f"control law: {', '.join(CONTROLLERS)} (default {DEFAULT_CONTROLLER})",
    )
    run.add_argument("--scenario", default="circle", help=f"{' | '.join(SCENARIOS)} (default circle)")
    run.add_argument("--radius", type=_float, default=0.020, help="circle radius [m] (default 0.02)")
    run.add_argument("--period", type=_float, default=4.0, help="circle period [s] (default 4)")
    run.add_argument("--depth", type=_float, default=0.100, help="insertion depth of the circle [m] (default 0.1)")
    run.add_argument("--duration", type=_float, default=8.0, help="simulated time [s] (default 8)")
    run.add_argument("--uncertainty", type=_float, default=0.2, help="mass/inertia spread of the true robot (0.2)")
    run.add_argument("--disturbance", default="sine", help=f"{' | '.join(KINDS)} (default sine)")
    run.add_argument(
        "--disturbance-amplitude",
        default=",".join(f"{a:g}" for a in DEFAULT_AMPLITUDE),
        help="one number or six comma-separated ones [N m] (default 5,5,2,0.5,0.5,0.2)",
    )
    run.add_argument("--disturbance-frequency", type=_float, default=1.0, help="sine frequency / noise band [Hz]")
    run.add_argument("--seed", type=_seed, default=0, help="seed of perturbation, noise and disturbance (default 0)")
    run.add_argument(
        "--path",
        default=None,
        metavar="FILE|NAME",
        help="CSV of t,x,y,z [s, m] in the trocar frame (scenario path), or a shipped path's name: "
        + ", ".join(shipped_paths()),
    )
    run.add_argument("--no-friction", action="store_true", help="leave friction out of the plant")
    run.add_argument("--sensor-noise", action="store_true", help="encoder quantisation and sensor noise")
    run.add_argument("--payload", type=_float, default=0.0, help="unknown tip payload [kg] (default 0)")
    run.add_argument(
        "--substeps", type=_int, default=None, help="plant sub-steps per 1 ms control period (ideal 1, realistic 4)"
    )
    run.add_argument("--integrator", default=INTEGRATORS[0], help=" | ".join(INTEGRATORS))
    run.add_argument(
        "--gain",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set a gain of the law: one number or six comma-separated ones (repeatable; see `telemanip gains`)",
    )
    run.add_argument("--latency-ms", type=_float, default=0.0, help="master-to-robot delay of a path replay [ms]")
    run.add_argument("--jitter-ms", type=_float, default=0.0, help="standard deviation of that delay [ms]")
    run.add_argument("--loss", type=_float, default=0.0, help="fraction of 1 kHz master packets lost (0-1)")
    _add_servo_arguments(run)
    run.add_argument("--json", dest="json_out", default=None, help="write metrics and configuration to FILE, or -")
    run.add_argument("--log", default=None, metavar="FILE.mcap", help="write an MCAP session log (Foxglove opens it)")
    run.add_argument("--quiet", action="store_true", help="no table, no progress")

    replay = commands.add_parser(
        "replay",
        help="run a session log again headless and compare",
        description=REPLAY_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    replay.add_argument(
        "log",
        metavar="FILE.mcap",
        help="a session log: `telemanip run --log FILE.mcap`, or the app's Download session log",
    )
    replay.add_argument("--quiet", action="store_true", help="no progress lines")

    task = commands.add_parser(
        "task", help="score a recorded master path on the camera-navigation task, or a camera on instruments"
    )
    task.add_argument(
        "--path",
        default=None,
        metavar="FILE|NAME",
        help="CSV of t,x,y,z [s, m] in the trocar frame (the master's target), or a shipped path's name "
        f"(default {DEFAULT_TASK_PATH}: a scripted visit of the five targets, each centred 50 mm away and held; "
        "with --instruments: none, the scope holds still or follows on auto)",
    )
    task.add_argument(
        "--instruments",
        default=None,
        metavar="FILE|NAME",
        help="CSV of t,left_x,left_y,left_z,right_x,right_y,right_z [s, m, trocar frame] for both instruments, "
        "or a shipped one's name (" + ", ".join(shipped_paths(instruments=True)) + "): score how the camera shows them",
    )
    task.add_argument(
        "--camera",
        default=None,
        metavar="MODE",
        help="with --instruments: auto (the autocamera follows them; the default) or manual (--path, or still)",
    )
    task.add_argument("--controller", default=DEFAULT_CONTROLLER, help=f"control law (default {DEFAULT_CONTROLLER})")
    task.add_argument("--optics", type=_float, default=0.0, help="optics angle of the scope [deg] (0)")
    task.add_argument("--latency-ms", type=_float, default=0.0, help="master-to-robot delay [ms]")
    task.add_argument("--jitter-ms", type=_float, default=0.0, help="standard deviation of that delay [ms]")
    task.add_argument("--loss", type=_float, default=0.0, help="fraction of master packets lost (0-1)")
    task.add_argument("--seed", type=_int, default=0, help="seed of the plant and the link (0)")
    task.add_argument("--json", dest="json_out", default=None, help="write the score to FILE, or -")
    task.add_argument("--quiet", action="store_true", help="no progress lines")

    gains = commands.add_parser("gains", help="list each law's gains with units, ranges and defaults")
    gains.add_argument("--controller", default=None, help="only this law")

    bench = commands.add_parser("bench", help="microseconds per control step for every law, and vs Robotics Toolbox")
    bench.add_argument("--json", dest="json_out", default=None, help="write the figures to FILE")
    bench.add_argument("--steps", type=_int, default=2000, help="steps per timed repeat (default 2000)")
    bench.add_argument("--repeats", type=_int, default=7, help="timed repeats per law (default 7)")
    bench.add_argument("--profile", default=None, metavar="LAW", help="also print where LAW's step spends its time")
    bench.add_argument(
        "--batch-sizes",
        default="1,16,64,256",
        metavar="N,N",
        help="batch sizes of the batched loop's figures (default 1,16,64,256; '' for none)",
    )
    bench.add_argument(
        "--teleop",
        action="store_true",
        help="time the live teleoperation step (afsmc_ctc, pd_ctc; fixture, 150 ms link, roll, master strokes) "
        "and run the headless real-time loop, with the instruments, the autocamera and the API streaming on and off",
    )
    bench.add_argument(
        "--seconds", type=float, default=20.0, help="with --teleop: seconds of the real-time loop per law (20)"
    )
    bench.add_argument(
        "--api-seconds",
        type=float,
        default=10.0,
        help="with --teleop: seconds of each phase of the API figures (headless engine, a client streaming "
        "servo_cp at 1 kHz, two reading measured_cp; default 10, 0 for none)",
    )
    _add_servo_arguments(bench)

    sweep = commands.add_parser("sweep", help="Monte Carlo robustness study over laws, uncertainty, disturbance, seeds")
    sweep.add_argument("--laws", default="pd_ctc,afsmc_ctc", help="comma-separated laws (default pd_ctc,afsmc_ctc)")
    sweep.add_argument("--uncertainty", default="0,0.2", help="comma-separated uncertainty levels (default 0,0.2)")
    sweep.add_argument("--amplitude", default="1", help="comma-separated sine-disturbance scales x default (1)")
    sweep.add_argument(
        "--robots", type=_int, default=4, help="true-robot draws per uncertainty level above 0 (default 4)"
    )
    sweep.add_argument(
        "--seeds", type=_int, default=4, help="disturbance seeds (sine phases) per robot (default 4; seed 0: phase 0)"
    )
    sweep.add_argument(
        "--batch-size", type=_int, default=64, help="most trials run together in one batch (default 64; 1: one by one)"
    )
    sweep.add_argument("--duration", type=_float, default=4.0, help="simulated time per trial [s] (default 4)")
    sweep.add_argument("--workers", type=_int, default=0, help="processes (default: all cores)")
    sweep.add_argument("--out", required=True, help="results folder (trials.csv, summary.csv, box_plots.png)")
    sweep.add_argument("--backend", default="local", help="local | ray (default local)")
    sweep.add_argument("--address", default=None, help="Ray cluster address to join (default: a local Ray)")
    sweep.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_servo_arguments(sweep)

    serve = commands.add_parser("serve", help="start the browser teleoperation app")
    serve.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1, this machine only)")
    serve.add_argument("--port", type=_int, default=8080, help="TCP port (default 8080; the next free one if taken)")
    serve.add_argument(
        "--headless", action="store_true", help="the engine and its API only, no browser app (programs drive it)"
    )
    serve.add_argument(
        "--api-endpoint",
        default=DEFAULT_ENDPOINT,
        help=f"where the API (Zenoh, CRTK keys, docs/api.md) listens (default {DEFAULT_ENDPOINT}, this machine only)",
    )
    serve.add_argument("--law", default=DEFAULT_CONTROLLER, help=f"control law (default {DEFAULT_CONTROLLER})")

    master = commands.add_parser("master", help="drive the arm from an input device, through the API")
    master.add_argument("device", help="spacemouse | gamepad")
    master.add_argument("--endpoint", default=DEFAULT_ENDPOINT, help=f"the engine's API (default {DEFAULT_ENDPOINT})")
    master.add_argument("--token", default=None, help="the token `telemanip serve` printed (beyond loopback)")
    master.add_argument(
        "--rate", type=_float, default=100.0, help="device reads and setpoints a second [Hz] (default 100)"
    )
    master.add_argument("--dead-zone", type=_float, default=0.1, help="deflection that reads zero, 0-0.5 (default 0.1)")

    camera = commands.add_parser("camera", help="run the autocamera as its own program, through the API")
    camera.add_argument("mode", help="auto: the scope follows the instruments (PSM1, PSM2)")
    camera.add_argument("--endpoint", default=DEFAULT_ENDPOINT, help=f"the engine's API (default {DEFAULT_ENDPOINT})")
    camera.add_argument("--token", default=None, help="the token `telemanip serve` printed (beyond loopback)")

    compare = commands.add_parser("compare", help="the paper's comparison: every law, three conditions, targets")
    compare.add_argument("--out", default=None, help="folder for comparison.json, comparison.csv and the PNG figures")
    compare.add_argument("--duration", type=_float, default=8.0, help="simulated time of every run [s] (default 8)")
    compare.add_argument("--no-robustness", action="store_true", help="skip the other circles and seeds")
    compare.add_argument("--no-figures", action="store_true", help="write no PNG files")
    compare.add_argument("--quiet", action="store_true", help="no progress lines")
    compare.add_argument(
        "--frontier",
        action="store_true",
        help="also run every law over a range of bandwidths (tip error vs chattering)",
    )
    compare.add_argument(
        "--rejection",
        action="store_true",
        help="also run the disturbance-rejection table: every law, amplitude x {0, 0.5, 1, 2}, 0.5-5 Hz",
    )
    _add_servo_arguments(compare)
    return parser


def parse_gains(items: list[str], law: str | None = None) -> dict[str, float | list[float]]:
    """``["K_D=100", "lambda=1,2,3,4,5,6"]`` -> {"K_D": 100.0, "lambda": [1, ..., 6]}.

    Args:
        items: the ``--gain`` values.
        law: the law they are for, if known: a name it lacks is refused here, with the nearest one.
    """
    gains: dict[str, float | list[float]] = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or not name.strip():
            raise _UsageError(f"--gain {item!r} must read NAME=VALUE")
        if law is not None:
            _choice(name.strip(), [gain.name for gain in CONTROLLERS[law].gains_spec], f"{law} gain")
        try:
            values = [float(v) for v in text.split(",")]
        except ValueError:
            raise _UsageError(f"--gain {item!r}: {text!r} is not one number or six comma-separated ones") from None
        gains[name.strip()] = values[0] if len(values) == 1 else values
    return gains


def _config_from(args: argparse.Namespace) -> ExperimentConfig:
    law = _choice(args.controller, CONTROLLERS, "controller")
    scenario = _choice(args.scenario, SCENARIOS, "scenario")
    if args.path is not None and scenario != "path":
        raise _UsageError(f"--path {args.path!r} is only read with --scenario path (the scenario is {scenario!r})")
    return ExperimentConfig(
        controller=law,
        scenario=scenario,
        radius=args.radius,
        period=args.period,
        depth=args.depth,
        duration=args.duration,
        uncertainty=args.uncertainty,
        disturbance=_choice(args.disturbance, KINDS, "disturbance"),
        disturbance_amplitude=tuple(parse_amplitude(args.disturbance_amplitude)),
        disturbance_frequency=args.disturbance_frequency,
        seed=args.seed,
        path=None if args.path is None else path_argument(args.path),
        friction=not args.no_friction,
        sensor_noise=args.sensor_noise,
        payload_mass=args.payload,
        integrator=_choice(args.integrator, INTEGRATORS, "integrator"),
        gains=parse_gains(args.gain, law),
        latency_ms=args.latency_ms,
        jitter_ms=args.jitter_ms,
        loss=args.loss,
        servo=servo_from(args, args.substeps, law),
    )


def servo_line(record: dict) -> str:
    """One line saying what the servo loop was, from :meth:`ServoLoop.describe`."""
    if record["velocity_estimator"] == "none":
        velocity = "true velocity"
    else:
        params = ", ".join(f"{k} {v:g}" for k, v in record["estimator_params"].items())
        velocity = f"velocity from {record['velocity_estimator']}" + (f" ({params})" if params else "")
    encoders = "encoder angles" if record["quantize"] else "true angles"
    return (
        f"servo {record['profile']}: delay {record['delay_steps']} samples, current loop "
        f"{1e3 * record['current_loop_tau']:g} ms, {record['substeps']} plant sub-steps, {encoders}, {velocity}"
    )


def format_table(metrics: RunMetrics, config: ExperimentConfig, servo: dict | None = None) -> str:
    """A readable summary of a run, every number with its unit."""
    joints = "".join(f"{'joint ' + str(j + 1):>11}" for j in range(6))
    lines = [
        f"controller {config.controller}, scenario {config.scenario}, {metrics.sim_time_s:g} s simulated, "
        f"uncertainty {config.uncertainty:g}, disturbance {config.disturbance}, seed {config.seed}",
        *([servo_line(servo)] if servo else []),
        f"{'':26}{joints}",
        f"{'mean |e| [rad]':26}" + "".join(f"{v:11.2e}" for v in metrics.joint_error_mean_rad),
        f"{'max |e| [rad]':26}" + "".join(f"{v:11.2e}" for v in metrics.joint_error_max_rad),
        f"{'torque RMS [N m]':26}" + "".join(f"{v:11.3f}" for v in metrics.torque_rms_Nm),
        f"tip error          RMS {metrics.tip_error_rms_mm:8.4f} mm   max {metrics.tip_error_max_mm:8.4f} mm",
        f"RCM (trocar) error RMS {metrics.rcm_error_rms_mm:8.4f} mm   max {metrics.rcm_error_max_mm:8.4f} mm",
        f"chattering {metrics.chattering_Nm:.5f} N m/step, ripple {metrics.torque_ripple_Nm:.5f} N m/step, "
        f"saturated {100 * metrics.saturated_fraction:.2f} % of steps",
        f"{metrics.steps} steps in {metrics.wall_time_s:.2f} s wall time, {metrics.real_time_factor:.1f}x real time",
    ]
    return "\n".join(lines)


def _write_json_atomically(path: Path, payload: dict) -> None:
    """JSON to ``path`` through :func:`_write_atomically`."""
    _write_atomically(path, (json.dumps(payload, indent=2) + "\n").encode(), option="--json")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _session_recorder(simulation, config: ExperimentConfig, log: str):
    """A recorder of the run for ``--log``, with the master path attached for an exact replay."""
    from telemanip.loop.session_log import SessionRecorder
    from telemanip.studies.replay import MASTER_PATH_ATTACHMENT

    if not log.endswith(".mcap"):
        raise _UsageError(f"--log {log!r} must name a .mcap file")
    if not Path(log).resolve().parent.is_dir():
        raise _UsageError(f"--log {log!r}: folder {str(Path(log).resolve().parent)!r} does not exist")
    trajectory = getattr(simulation.reference, "trajectory", None)
    sent = getattr(trajectory, "trajectory", trajectory)  # before the link's delay, if any
    recorder = SessionRecorder(
        simulation, master=(lambda t: sent.sample(t)[0]) if sent is not None else None, configuration=config.to_dict()
    ).attach()
    if config.scenario == "path":
        recorder.attachments[MASTER_PATH_ATTACHMENT] = Path(config.path).read_bytes()
    recorder.event(0.0, "info", "start", f"{config.controller} on the {config.scenario} scenario")
    return recorder


def _write_atomically(path: Path, data: bytes, option: str = "--log") -> None:
    """Bytes to a temporary file beside ``path``, then renamed: a failed run leaves nothing behind.

    The file gets the mode ``open()`` would give it (mkstemp makes it 0600).
    """
    directory = path.resolve().parent
    if not directory.is_dir():
        raise TelemanipError(f"{option} {str(path)!r}: folder {str(directory)!r} does not exist")
    handle, temporary = tempfile.mkstemp(dir=directory, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.chmod(temporary, 0o666 & ~_umask())
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def task_command(args: argparse.Namespace) -> int:
    """``telemanip task``: run a master path through the live pipeline and score the camera-navigation task."""
    from telemanip.sim.latency import LinkSettings
    from telemanip.teleop.patient import score_path
    from telemanip.teleop.session import PlantSettings

    _choice(args.controller, CONTROLLERS, "controller")
    if args.instruments is not None:
        return _instrument_task(args)
    if args.camera is not None:
        raise _UsageError("--camera chooses how the scope follows the instruments: give --instruments too")
    args.path = DEFAULT_TASK_PATH if args.path is None else args.path
    path = path_argument(args.path)
    link = LinkSettings(latency=1e-3 * args.latency_ms, jitter=1e-3 * args.jitter_ms, loss=args.loss, seed=args.seed)
    if args.json_out not in (None, "-") and not Path(args.json_out).resolve().parent.is_dir():
        raise _UsageError(f"--json {args.json_out!r}: its folder does not exist")
    score = score_path(
        path,
        controller=args.controller,
        plant=PlantSettings(seed=args.seed),
        master_link=link,
        optics_deg=args.optics,
        progress=_progress(args.quiet),
    )
    payload = {**score.to_dict(), "configuration": {**vars(args), "command": "task"}}
    if args.json_out == "-":
        json.dump(_finite(payload), sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(score.format())
        print(score.format_trainer())
        if args.json_out:
            _write_json_atomically(Path(args.json_out), _finite(payload))
    return 0


def _instrument_task(args: argparse.Namespace) -> int:
    """``telemanip task --instruments``: both tools on their path, the camera on auto, manual or still, scored."""
    from telemanip.teleop.instrument_task import CAMERA_CHOICES, score_instruments
    from telemanip.teleop.session import PlantSettings

    camera = _choice(args.camera or "auto", CAMERA_CHOICES, "camera")
    if args.optics != 0.0:
        raise _UsageError(f"--optics {args.optics:g}: the instrument task scores 0 deg optics (the autocamera's)")
    if any((args.latency_ms, args.jitter_ms, args.loss)):
        raise _UsageError("--latency-ms, --jitter-ms and --loss apply to the camera-navigation task only")
    if camera == "auto" and args.path is not None:
        raise _UsageError("--path drives the scope by hand: give it with --camera manual, not auto")
    instruments = path_argument(args.instruments, "--instruments")
    scope_path = None if args.path is None else path_argument(args.path)
    if args.json_out not in (None, "-") and not Path(args.json_out).resolve().parent.is_dir():
        raise _UsageError(f"--json {args.json_out!r}: its folder does not exist")
    score = score_instruments(
        instruments,
        camera=camera,
        scope_path=scope_path,
        controller=args.controller,
        plant=PlantSettings(seed=args.seed),
        progress=_progress(args.quiet),
    )
    payload = {**score.to_dict(), "configuration": {**vars(args), "camera": camera, "command": "task"}}
    if args.json_out == "-":
        json.dump(_finite(payload), sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(score.format())
        if args.json_out:
            _write_json_atomically(Path(args.json_out), _finite(payload))
    return 0


def _is_mcap(path: Path) -> bool:
    """``path`` is a file that begins as an MCAP file does (anything else is refused in one line)."""
    from mcap.writer import MCAP0_MAGIC as MCAP_MAGIC  # the specification's first bytes

    try:
        with open(path, "rb") as stream:
            return stream.read(len(MCAP_MAGIC)) == MCAP_MAGIC
    except OSError:
        return False


def replay_command(args: argparse.Namespace) -> int:
    """``telemanip replay``: run a session log again, headless, and print how the replay differs from it.

    A ``telemanip run --log`` log is replayed from its configuration (:mod:`telemanip.studies.replay`),
    an app session's from its logged joint reference (:mod:`telemanip.teleop.session_replay`).
    """
    from telemanip.loop.session_log import REPLAY_TOPICS, read_session_log
    from telemanip.studies.replay import APP_SCENARIO, replay_run

    say = _progress(args.quiet)
    if say is not None and _is_mcap(Path(args.log)):  # decoding takes a second or more per minute of session
        say(f"replay: reading {args.log} ({Path(args.log).stat().st_size / 1e6:.1f} MB)")
    log = read_session_log(args.log, REPLAY_TOPICS)
    if log.configuration.get("scenario") == APP_SCENARIO:
        from telemanip.teleop.session_replay import replay_session

        run = replay_session(log, progress=say)
    else:
        run = replay_run(log, progress=say)
    print(run.comparison().format())
    return 0


def _progress(quiet: bool):
    """Where a command's progress lines go: stderr (the results go to stdout), or nowhere with ``--quiet``."""
    if quiet:
        return None
    return lambda line: print(line, file=sys.stderr, flush=True)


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
    servo_record = simulation.servo.describe()
    recorder = _session_recorder(simulation, config, args.log) if args.log else None
    metrics = simulation.run(config.duration, progress=_progress(args.quiet))
    if recorder is not None:
        recorder.event(simulation.t, "info", "end", f"max tip error {metrics.tip_error_max_mm:.4f} mm")
        _write_atomically(Path(args.log), recorder.to_bytes())
    payload = _finite({**metrics.to_dict(), "configuration": config.to_dict(), "servo": servo_record})
    if not args.quiet and args.json_out != "-":
        print(format_table(metrics, config, servo_record))
    if args.json_out == "-":
        if not args.quiet:
            print(format_table(metrics, config, servo_record), file=sys.stderr)
        json.dump(payload, sys.stdout, indent=2)
        sys.stdout.write("\n")
    elif args.json_out:
        _write_json_atomically(Path(args.json_out), payload)
    return 0


def gains_command(args: argparse.Namespace) -> int:
    """``telemanip gains``: the declared gains of every law."""
    names = [args.controller] if args.controller else list(CONTROLLERS)
    for name in names:
        _choice(name, CONTROLLERS, "controller")
        print(f"{name}: {CONTROLLERS[name].__doc__.strip().splitlines()[0]}")
        for gain in CONTROLLERS[name].gains_spec:
            default = gain.default if isinstance(gain.default, float) else ",".join(f"{v:g}" for v in gain.default)
            bounds = f"[{gain.unit}] in [{gain.low:g}, {gain.high:g}]"
            print(f"  {gain.name:18} {bounds}, default {default}: {gain.description}")
    return 0


def bench_command(args: argparse.Namespace) -> int:
    """``telemanip bench``: time every law, print the table, optionally write JSON and a profile."""
    from telemanip.studies.bench import format_bench, profile_law, run_bench

    if args.steps < 100 or args.repeats < 1:
        raise _UsageError(f"--steps {args.steps} must be >= 100 and --repeats {args.repeats} >= 1")
    if args.profile is not None:
        _choice(args.profile, CONTROLLERS, "controller")
    sizes = _list(args.batch_sizes, int, "--batch-sizes")
    if any(size < 1 for size in sizes):
        raise _UsageError(f"--batch-sizes {args.batch_sizes!r} must be integers >= 1")
    servo = servo_from(args)
    say = lambda line: print(line, file=sys.stderr)  # noqa: E731 - progress on stderr, the table on stdout
    if args.teleop:
        return _teleop_bench(args, say)
    result = run_bench(steps=args.steps, repeats=args.repeats, progress=say, servo=servo)
    print(format_bench(result))
    if sizes:
        from telemanip.studies.bench import (
            IDEAL_TEMPLATE,
            REALISTIC_TEMPLATE,
            combine_with_single_bench,
            format_batched_beside_toolbox,
            run_batch_bench,
        )

        batches = [
            run_batch_bench(
                sizes=sizes,
                single_steps=args.steps,
                trial_steps=20 * args.steps,  # about a batch of 64 runs args.steps / 3 steps a repeat
                repeats=min(args.repeats, 5),
                progress=say,
                template=template,
            )
            for template in (IDEAL_TEMPLATE, REALISTIC_TEMPLATE)
        ]
        result = combine_with_single_bench(result, *batches)
        print(format_batched_beside_toolbox(result))
    if args.profile:
        print(profile_law(args.profile, servo=servo))
    if args.json_out:
        _write_json_atomically(Path(args.json_out), _finite(result))
    return 0


def _teleop_bench(args: argparse.Namespace, say) -> int:
    """``telemanip bench --teleop``: the live step of each law and its real-time loop (realistic servo loop)."""
    from telemanip.teleop.step_bench import format_teleop_bench, run_teleop_bench

    if not (math.isfinite(args.seconds) and 0.0 <= args.seconds <= 600.0):
        raise _UsageError(f"--seconds {args.seconds!r} must lie in [0, 600]")
    if getattr(args, "servo", "realistic") != "realistic":
        raise _UsageError("bench --teleop runs the live session's servo loop, the realistic one: drop --servo")
    if not (math.isfinite(args.api_seconds) and 0.0 <= args.api_seconds <= 600.0):
        raise _UsageError(f"--api-seconds {args.api_seconds!r} must lie in [0, 600]")
    result = run_teleop_bench(steps=max(args.steps, 1000), seconds=args.seconds, progress=say)
    print(format_teleop_bench(result))
    if args.api_seconds > 0:
        from telemanip.controllers import DEFAULT_CONTROLLER
        from telemanip.teleop.api_bench import format_api_bench, run_api_bench

        result["api"] = run_api_bench(DEFAULT_CONTROLLER, args.api_seconds, progress=say)
        print(format_api_bench(result["api"]))
    if args.json_out:
        _write_json_atomically(Path(args.json_out), _finite(result))
    return 0


def _list(text: str, convert, what: str) -> list:
    try:
        return [convert(item.strip()) for item in text.split(",") if item.strip()]
    except ValueError:
        raise _UsageError(f"{what} {text!r} must be comma-separated values") from None


def sweep_command(args: argparse.Namespace) -> int:
    """``telemanip sweep``: run the grid (resuming), print and write the summary and box plots."""
    from telemanip.studies.sweep import (
        BACKENDS,
        format_summary,
        make_grid,
        run_sweep,
        summarise,
        write_box_plots,
        write_summary,
    )

    laws = [_choice(law, CONTROLLERS, "law") for law in _list(args.laws, str, "--laws")]
    _choice(args.backend, BACKENDS, "backend")
    trials = make_grid(
        laws,
        _list(args.uncertainty, float, "--uncertainty"),
        _list(args.amplitude, float, "--amplitude"),
        args.seeds,
        args.duration,
        servo_from(args),
        robots=args.robots,
    )
    out = Path(args.out)

    def progress(line: str) -> None:
        if not args.quiet:
            print("\r" + line, end="", file=sys.stderr, flush=True)

    report = run_sweep(trials, out, args.workers, args.backend, args.address, progress, batch_size=args.batch_size)
    if not args.quiet and report["ran"]:
        print(file=sys.stderr)
    summary = summarise(out)
    write_summary(summary, out)
    print(format_summary(summary))
    print(
        f"{report['ran']} trials run in {report['batches']} batches, {report['skipped']} already done; "
        f"{report['wall_time_s']:.1f} s wall time, "
        f"{report['trials_per_s']:.2f} trials/s with {report['workers']} workers ({args.backend})"
    )
    plot = write_box_plots(out)
    if plot:
        print(f"wrote {out / 'trials.csv'}, {out / 'summary.csv'}, {plot}")
    return 0


def compare_command(args: argparse.Namespace) -> int:
    """``telemanip compare``: run, print the table, write JSON, CSV and figures."""
    from telemanip.studies.compare import format_comparison, run_comparison, write_csv

    out = Path(args.out) if args.out else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    if out is not None and not args.no_figures:
        from telemanip.studies.report_figures import _pyplot

        _pyplot()  # fail now, not after the runs, if matplotlib is missing

    progress = _progress(args.quiet)
    if args.servo != "realistic":
        raise _UsageError(f"--servo {args.servo!r}: compare runs both profiles; its options set the realistic one")
    base = ExperimentConfig(duration=args.duration, servo=servo_from(args))
    base.validate()
    result = run_comparison(base, robustness=not args.no_robustness, progress=progress)
    print(format_comparison(result))
    frontier = None
    if args.frontier:
        from telemanip.studies.frontier import COMPARE_VARIANTS, format_frontier, run_frontier

        frontier = run_frontier(base, progress=progress, variants=COMPARE_VARIANTS)
        print(format_frontier(frontier))
    rejection = None
    if args.rejection:
        from telemanip.studies.rejection import format_rejection, run_rejection

        rejection = run_rejection(base, progress=progress)
        print(format_rejection(rejection))
    if out is not None:
        _write_json_atomically(out / "comparison.json", _finite(result.to_dict()))
        write_csv(result, out / "comparison.csv")
        written = [out / "comparison.json", out / "comparison.csv"]
        if frontier is not None:
            from telemanip.studies.frontier import write_frontier_csv

            write_frontier_csv(frontier, out / "frontier.csv")
            written.append(out / "frontier.csv")
        if rejection is not None:
            from telemanip.studies.rejection import write_rejection_csv

            write_rejection_csv(rejection, out / "rejection.csv")
            written.append(out / "rejection.csv")
        if not args.no_figures:
            from telemanip.studies.report_figures import write_figures, write_frontier_figure

            written += write_figures(result, out)
            if frontier is not None:
                written.append(write_frontier_figure(frontier, out / "frontier.png"))
            if rejection is not None:
                from telemanip.studies.rejection import write_rejection_figure

                written.append(write_rejection_figure(rejection, out / "rejection.png"))
        print("wrote " + ", ".join(str(p) for p in written))
    return 0


def serve_command(args: argparse.Namespace) -> int:
    """``telemanip serve``: the browser app with the engine and its API, or (``--headless``) the engine alone."""
    from telemanip.crtk.zenoh_config import check_endpoint

    try:
        endpoint = check_endpoint(args.api_endpoint)
    except ValueError as error:
        raise _UsageError(str(error)) from None
    law = _choice(args.law, CONTROLLERS, "law")
    if args.headless:
        from telemanip.teleop.engine_process import EngineSettings
        from telemanip.teleop.headless_server import serve_headless

        return serve_headless(EngineSettings(controller=law, api_endpoint=endpoint))
    from telemanip_app.main import serve  # the viewer is imported only by this command

    return serve(args.host, args.port, api_endpoint=endpoint, controller=law)


#: ``telemanip master`` devices: name -> (module, opener).
MASTER_DEVICES = {
    "spacemouse": ("telemanip.masters.spacemouse", "open_spacemouse"),
    "gamepad": ("telemanip.masters.gamepad", "open_gamepad"),
}


def master_command(args: argparse.Namespace) -> int:
    """``telemanip master DEVICE``: rate control of the tip from a SpaceMouse or a gamepad, over the API."""
    import importlib

    from telemanip.crtk import Arm, CrtkError
    from telemanip.masters import MasterLoop, RateControl
    from telemanip.masters.spacemouse import DeviceMissingError

    name = _choice(args.device, MASTER_DEVICES, "device")
    if not 1.0 <= args.rate <= 1000.0:
        raise _UsageError(f"--rate {args.rate:g} Hz must lie in [1, 1000] Hz")
    try:
        control = RateControl(dead_zone=args.dead_zone)
    except ValueError as error:
        raise _UsageError(str(error)) from None
    module, opener = MASTER_DEVICES[name]
    try:
        read = getattr(importlib.import_module(module), opener)()
    except DeviceMissingError as error:
        print(f"telemanip: error: no {name}: {error}", file=sys.stderr)
        return 2
    try:
        with Arm(endpoint=args.endpoint, token=args.token, client_name=f"{name} master") as arm:
            sent = MasterLoop(arm, read, control, args.rate).run(say=print)
    except CrtkError as error:
        print(f"telemanip: error: {error}", file=sys.stderr)
        return 2
    print(f"telemanip: sent {sent} setpoints; control released")
    return 0


def camera_command(args: argparse.Namespace) -> int:
    """``telemanip camera auto``: the autocamera as its own process, holding the camera's grant."""
    import signal

    from telemanip.autocamera.api_client import run_camera

    _choice(args.mode, ("auto",), "camera mode")
    interrupted: list[int] = []  # a handler must not take a lock: it appends, the loop polls
    previous = signal.signal(signal.SIGINT, lambda number, frame: interrupted.append(number))
    try:
        return run_camera(args.endpoint, args.token, should_stop=lambda: bool(interrupted), say=print)
    finally:
        signal.signal(signal.SIGINT, previous)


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
        if args.command == "serve":
            return serve_command(args)
        if args.command == "sweep":
            return sweep_command(args)
        if args.command == "bench":
            return bench_command(args)
        if args.command == "gains":
            return gains_command(args)
        if args.command == "replay":
            return replay_command(args)
        if args.command == "task":
            return task_command(args)
        if args.command == "compare":
            return compare_command(args)
        if args.command == "master":
            return master_command(args)
        if args.command == "camera":
            return camera_command(args)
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
